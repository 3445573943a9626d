"""Region features shared by the recognizer and the tree compiler, on shapes with known answers."""

import math

import numpy as np
import pytest
import trimesh

from scenes.errors import InputError
from tree.dome import dodecahedral_dome
from vision.features import (canonical_axis, deskew, egi, face_inertia, face_shape, mask_moments, mean_normal,
                             needle_areas, surface_characteristics)

PIX = 0.0005


def tilted_rectangle(a, b, spin_deg, tilt_deg, size=160):
    """The image (orthographic, PIX per pixel) of an a x b rectangle turned by ``spin`` in its
    own plane, the plane then tilted by ``tilt`` about the image's y axis; and its normal."""
    tilt, spin = math.radians(tilt_deg), math.radians(spin_deg)
    v, u = np.mgrid[0:size, 0:size]
    x = (u - (size - 1) / 2) * PIX / math.cos(tilt)  # back into the plane
    y = (v - (size - 1) / 2) * PIX
    along = x * math.cos(spin) + y * math.sin(spin)
    across = -x * math.sin(spin) + y * math.cos(spin)
    mask = (np.abs(along) <= a / 2) & (np.abs(across) <= b / 2)
    return mask, np.array([math.sin(tilt), 0.0, -math.cos(tilt)])


def test_affine_recovery_returns_the_original_inertia_of_a_tilted_square():
    mask, n = tilted_rectangle(0.04, 0.04, 0, 55, size=200)
    assert mask_moments(mask).elongation < 0.4  # the image is far from square ...
    fi = face_inertia(mask, n, PIX)
    assert fi.area == pytest.approx(0.04**2, rel=0.03)  # ... the face is
    assert fi.moments == pytest.approx([0.04**2 / 12] * 2, rel=0.04)
    assert fi.elongation > 0.95


def test_affine_recovery_of_a_turned_rectangle_finds_its_axis():
    mask, n = tilted_rectangle(0.04, 0.01, 30, 40)
    fi = face_inertia(mask, n, PIX)
    assert fi.area == pytest.approx(0.04 * 0.01, rel=0.03)
    assert fi.moments == pytest.approx([0.01**2 / 12, 0.04**2 / 12], rel=0.05)
    # the long side's direction in the image: (cos 30 * cos 40, sin 30) before normalising
    expected = math.atan2(math.sin(math.radians(30)), math.cos(math.radians(30)) * math.cos(math.radians(40)))
    assert fi.major_axis == pytest.approx(expected, abs=0.02)
    d = face_shape(mask, n, PIX, bins=36)
    # from the centre: half the long side along the axis, half the short side across it
    assert d[0] == pytest.approx(0.02, rel=0.05) and d[9] == pytest.approx(0.005, rel=0.15)
    assert d.max() == pytest.approx(math.hypot(0.02, 0.005), rel=0.05)


def test_the_canonical_axis_is_the_image_of_the_faces_own_axis():
    mask, n = tilted_rectangle(0.04, 0.01, 30, 40)
    expected = math.atan2(math.sin(math.radians(30)), math.cos(math.radians(30)) * math.cos(math.radians(40)))
    image_axis = mask_moments(mask).major_axis
    assert abs(image_axis - expected) > 0.01  # the image's own axis is not the face's ...
    got = canonical_axis(mask, n, PIX)
    assert abs(np.angle(np.exp(2j * (got - expected)))) / 2 < 0.02  # ... this is (either end: a rectangle)
    # a triangle is skewed towards its apex: the axis ends there
    v, u = np.mgrid[0:120, 0:120]
    tri = (u >= 20) & (u <= 100) & (np.abs(v - 60) <= (100 - u) * 0.25)  # wide at u = 20, apex at u = 100
    assert abs(np.angle(np.exp(1j * canonical_axis(tri, [0, 0, -1.0], PIX)))) < 0.02
    # the EGI mass centre weights each pixel by the surface it sees
    assert np.allclose(mean_normal([[0, 0, -1.0], [0.6, 0, -0.8]]), np.array([0.6 / 0.8, 0, -2]) / np.linalg.norm([0.75, 0, -2]))


def test_the_egi_of_a_box_has_six_spikes_of_the_face_areas():
    box = trimesh.creation.box((0.06, 0.04, 0.02))
    dome = dodecahedral_dome(1)
    h = egi(box.face_normals, box.area_faces, dome.centres)
    spikes = np.sort(h)[::-1][:6]
    assert spikes == pytest.approx(sorted([0.04 * 0.02] * 2 + [0.06 * 0.02] * 2 + [0.06 * 0.04] * 2, reverse=True))
    assert np.count_nonzero(h) == 6 and h.sum() == pytest.approx(box.area)
    # a needle map pixel stands for pixel^2 / |n_z| of surface
    assert needle_areas([[0, 0, -1.0], [0.6, 0, -0.8]], PIX) == pytest.approx([PIX**2, PIX**2 / 0.8])


def synthetic_normals(kind, size=80, radius=0.02):
    """Needle maps (orthographic, PIX per pixel) of a plane, a cylinder along y and a sphere,
    each ``radius`` in curvature where curved; and their masks."""
    v, u = np.mgrid[0:size, 0:size]
    x, y = (u - (size - 1) / 2) * PIX, (v - (size - 1) / 2) * PIX
    if kind == "saddle":  # z = (x^2 - y^2) / (2 r)
        p, q = x / radius, -y / radius
        n = np.stack([p, q, -np.ones_like(p)], axis=-1)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        return n, (x**2 + y**2) < (0.8 * radius) ** 2
    if kind == "plane":
        n = np.broadcast_to(np.array([0.2, 0.1, -1.0]) / np.linalg.norm([0.2, 0.1, -1.0]), (size, size, 3)).copy()
        return n, np.ones((size, size), bool)
    if kind == "cylinder":
        inside = np.abs(x) < 0.8 * radius
        n = np.stack([x / radius, np.zeros_like(x), -np.sqrt(np.clip(1 - (x / radius) ** 2, 0, 1))], axis=-1)
        return n, inside
    r2 = x**2 + y**2
    inside = r2 < (0.8 * radius) ** 2
    n = np.stack([x / radius, y / radius, -np.sqrt(np.clip(1 - r2 / radius**2, 0, 1))], axis=-1)
    return n, inside


@pytest.mark.parametrize("kind, expected", [("plane", 0), ("cylinder", 1), ("sphere", 2), ("saddle", 3)])
def test_surface_characteristics_of_a_plane_a_cylinder_a_sphere_and_a_saddle(kind, expected):
    n, mask = synthetic_normals(kind)
    fractions = surface_characteristics(n, mask, PIX)
    assert fractions.sum() == pytest.approx(1.0)
    assert np.argmax(fractions) == expected and fractions[expected] > 0.9


def test_bad_feature_inputs_are_refused():
    with pytest.raises(InputError, match="87 deg"):
        deskew([1.0, 0, 0])
    with pytest.raises(InputError, match="no pixel set"):
        mask_moments(np.zeros((4, 4), bool))
    with pytest.raises(InputError, match="one each"):
        egi(np.zeros((3, 3)), np.ones(2), np.eye(3))


def test_a_nan_curvature_puts_a_pixel_in_no_surface_class():
    from vision.features import surface_characteristics, surface_classes

    normals = np.zeros((40, 40, 3))
    normals[..., 2] = -1.0
    normals[5, 5] = np.nan  # its smoothing spreads NaN a few pixels around it
    mask = np.ones((40, 40), dtype=bool)
    classes = surface_classes(normals, mask, 0.001)
    assert classes[5, 5] == -1 and classes[30, 30] == 0
    assert np.allclose(surface_characteristics(normals, mask, 0.001), [1.0, 0.0, 0.0, 0.0])
