"""The dodecahedral geodesic dome: 60 viewer directions 22-24 deg apart, and its subdivisions."""

import numpy as np
import pytest

from scenes.errors import InputError
from tree.dome import dodecahedral_dome, viewer_frame


def neighbour_angles(dome):
    c = dome.centres
    nb = dome.neighbours()
    assert (nb >= 0).all()
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", np.repeat(c, 3, axis=0), c[nb.ravel()]), -1, 1)))


def test_the_dome_has_60_congruent_faces_22_to_24_deg_apart():
    dome = dodecahedral_dome()
    c = dome.centres
    assert c.shape == (60, 3) and np.allclose(np.linalg.norm(c, axis=1), 1.0)
    angles = neighbour_angles(dome)
    assert angles.min() > 21.8 and angles.max() < 24.1
    # congruent: equal solid angles, 4 pi in all; symmetric: the centres sum to nothing
    assert np.allclose(dome.solid_angles, 4 * np.pi / 60)
    assert np.allclose(c.sum(axis=0), 0.0, atol=1e-12)
    # every direction is nearest to its own centre; no two centres coincide
    assert np.array_equal(dome.nearest(c), np.arange(60))


@pytest.mark.parametrize("level, faces, lo, hi", [(1, 240, 10.5, 12.2), (2, 960, 5.0, 6.2)])
def test_subdivisions_are_finer_and_cover_the_sphere(level, faces, lo, hi):
    dome = dodecahedral_dome(level)
    assert len(dome.centres) == faces
    assert dome.solid_angles.sum() == pytest.approx(4 * np.pi)
    angles = neighbour_angles(dome)
    assert angles.min() > lo and angles.max() < hi


def test_viewer_frame_looks_along_minus_the_direction():
    for d in ([0, 0, 1.0], [1.0, 2.0, -0.5], [0, 0, -1.0]):
        R = viewer_frame(d)
        assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
        assert np.allclose(R[2], -np.asarray(d) / np.linalg.norm(d))
    with pytest.raises(InputError, match="non-zero"):
        viewer_frame([0, 0, 0])
    with pytest.raises(InputError, match="subdivisions"):
        dodecahedral_dome(7)
