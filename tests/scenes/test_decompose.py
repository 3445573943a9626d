"""Convex decomposition: cached on disk, and holes stay open."""

import numpy as np
import scipy.spatial

from scenes import decompose


def inside_any_hull(point, hulls):
    for v, _ in hulls:
        eq = scipy.spatial.ConvexHull(v).equations
        if np.all(eq[:, :3] @ point + eq[:, 3] <= 1e-9):
            return True
    return False


def test_decomposition_is_cached_and_read_back(tmp_path, holed_block, monkeypatch):
    path = decompose.hull_file(holed_block.mesh, folder=tmp_path)
    first = path.read_bytes()

    def fail(*args, **kwargs):
        raise AssertionError("CoACD ran again although the result is cached")

    monkeypatch.setattr(decompose, "_run_coacd", fail)
    assert decompose.hull_file(holed_block.mesh, folder=tmp_path) == path
    assert path.read_bytes() == first
    hulls = decompose.read_hulls(path)
    assert 1 < len(hulls) <= 12


def test_holed_block_keeps_its_hole_open(holed_block):
    hulls = decompose.read_hulls(decompose.hull_file(holed_block.mesh))
    to_obj = -holed_block.T_source_obj[:3, 3]
    hole_centre = np.array([-0.0125, 0.0, 0.012]) + to_obj  # design frame -> object frame
    solid_point = np.array([-0.025, 0.0, 0.012]) + to_obj
    assert not inside_any_hull(hole_centre, hulls)
    assert inside_any_hull(solid_point, hulls)
    total = sum(scipy.spatial.ConvexHull(v).volume for v, _ in hulls)
    assert holed_block.volume * 0.98 < total < holed_block.volume * 1.15
