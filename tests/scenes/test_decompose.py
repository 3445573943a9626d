"""Convex decomposition: cached on disk, and holes stay open."""

import numpy as np
import pytest
import scipy.spatial

from scenes import decompose


MARGIN = decompose.DecompositionSettings().margin


def inside_any_hull(point, hulls, inflate=MARGIN):
    """Whether ``point`` is inside a hull once pybullet has wrapped it in its margin."""
    for v, _ in hulls:
        eq = scipy.spatial.ConvexHull(v).equations
        if np.all(eq[:, :3] @ point + eq[:, 3] - inflate <= 1e-9):
            return True
    return False


def inflated_volume(v, inflate=MARGIN):
    eq = scipy.spatial.ConvexHull(v).equations
    inner = scipy.spatial.HalfspaceIntersection(np.c_[eq[:, :3], eq[:, 3] - inflate], v.mean(axis=0))
    return scipy.spatial.ConvexHull(inner.intersections).volume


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
    # what ships is what CoACD makes (bytes may differ by platform: the hulls, their volume)
    shipped = decompose.read_hulls(decompose.SHIPPED / path.name)
    assert len(shipped) == len(hulls)
    volume = [sum(scipy.spatial.ConvexHull(v).volume for v, _ in h) for h in (hulls, shipped)]
    assert volume[1] == pytest.approx(volume[0], rel=0.02)


def test_every_builtin_part_ships_its_decomposition(tmp_path, monkeypatch):
    from scenes.library import builtin_names, load_part

    def fail(*args, **kwargs):
        raise AssertionError("CoACD ran although the decomposition ships")

    monkeypatch.setenv("BINPICK_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(decompose, "_run_coacd", fail)
    for name in builtin_names():
        path = decompose.hull_file(load_part(name).mesh)
        assert path.parent == decompose.SHIPPED and len(decompose.read_hulls(path)) >= 1, name
    assert sorted(p.name for p in decompose.SHIPPED.glob("*.obj")) == sorted(
        decompose.hull_file(load_part(n).mesh).name for n in builtin_names())  # nothing stale ships


def test_holed_block_keeps_its_hole_open(holed_block):
    hulls = decompose.read_hulls(decompose.hull_file(holed_block.mesh))
    to_obj = -holed_block.T_source_obj[:3, 3]
    hole_centre = np.array([-0.0125, 0.0, 0.012]) + to_obj  # design frame -> object frame
    solid_point = np.array([-0.025, 0.0, 0.012]) + to_obj
    assert not inside_any_hull(hole_centre, hulls)
    assert inside_any_hull(solid_point, hulls)
    total = sum(inflated_volume(v) for v, _ in hulls)  # planes moved out; corners not rounded
    assert holed_block.volume * 0.98 < total < holed_block.volume * 1.15


def test_hulls_are_shrunk_by_the_collision_margin():
    cube = np.array([[x, y, z] for x in (-0.005, 0.005) for y in (-0.005, 0.005) for z in (-0.005, 0.005)])
    v, tris = decompose.shrink_hull(cube, 0.001)
    np.testing.assert_allclose(np.sort(np.abs(v), axis=0), np.full((8, 3), 0.004), atol=1e-12)
    assert len(tris) == 12
    # a slab whose half-thickness is under 4/3 margin keeps a quarter of it
    slab = cube * [1, 1, 0.2]
    v, _ = decompose.shrink_hull(slab, 0.001)
    np.testing.assert_allclose(np.abs(v[:, 2]), 0.00025, atol=1e-12)
