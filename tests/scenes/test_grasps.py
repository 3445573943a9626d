"""Grasp candidates and planning on the holed block, whose design gives the answers
(scenes.solids.holed_block: box x -30..30, y -20..20, z 0..24 mm; the step removes x 5..30
above z 12; a hole of radius 7 about x -12.5, y 0)."""

import numpy as np
import pytest
import trimesh

from scenes.grasps import AVOID_RADIUS, DEFAULT_GRIPPER, HULL_ALLOWANCE, MeshRays, candidates, placed, plan
from scenes.transforms import invert_transform, make_transform

R_CUP = DEFAULT_GRIPPER.cup_radius


def _design(block, points_obj):
    """Object-frame points in design millimetres."""
    T = block.T_source_obj
    return (np.asarray(points_obj) @ T[:3, :3].T + T[:3, 3]) * 1000


def test_suction_points_keep_the_cup_on_one_face(holed_block):
    c = candidates(holed_block, "suction")
    assert len(c.points) > 50
    d = _design(holed_block, c.points)
    on_high = np.isclose(c.normals[:, 2], 1.0) & np.isclose(d[:, 2], 24.0, atol=1e-6)
    assert on_high.sum() > 5
    slack = 1000 * (DEFAULT_GRIPPER.seal_tolerance - HULL_ALLOWANCE) + 1e-6  # the rim may hang over an edge this little
    x, y = d[on_high, 0], d[on_high, 1]
    assert np.all(np.hypot(x + 12.5, y) >= 7 + 1000 * R_CUP - slack)  # clear of the hole
    assert np.all((x >= -30 + 1000 * R_CUP - slack) & (x <= 5 - 1000 * R_CUP + slack))
    assert np.all(np.abs(y) <= 20 - 1000 * R_CUP + slack)


def test_jaw_pairs_across_the_width_are_40_mm_apart(holed_block):
    c = candidates(holed_block, "parallel_jaw")
    across = np.abs(c.normals[:, 1]) > 0.999
    assert across.sum() > 20
    np.testing.assert_allclose(c.widths[across], 0.040, atol=1e-6)
    np.testing.assert_allclose(_design(holed_block, c.points[across])[:, 1], 0.0, atol=1e-6)  # midway


def _lying(block):
    return make_transform(np.eye(3), (0.0, 0.0, 0.0)) @ block.T_source_obj


def test_a_lone_flat_block_is_taken_straight_down_on_a_top(holed_block):
    T = _lying(holed_block)
    picks = plan(holed_block, T, "suction", MeshRays(placed(holed_block, T, hulls=False)))
    assert picks
    best = picks[0]
    np.testing.assert_allclose(best.approach, [0, 0, -1], atol=1e-9)
    z = _design(holed_block, (invert_transform(T) @ np.r_[best.point, 1.0])[None, :3])[0, 2]
    assert z == pytest.approx(24.0, abs=1e-6) or z == pytest.approx(12.0, abs=1e-6)


def test_a_lid_over_the_block_leaves_no_grasp(holed_block):
    T = _lying(holed_block)
    lid = trimesh.creation.box(extents=(0.2, 0.2, 0.005))
    lid.apply_translation((0, 0, 0.04))
    for kind in ("suction", "parallel_jaw"):
        rays = MeshRays(placed(holed_block, T, hulls=kind != "suction"), [lid])
        assert plan(holed_block, T, kind, rays) == []


def test_a_grasp_that_failed_is_not_planned_again(holed_block):
    T = _lying(holed_block)
    rays = MeshRays(placed(holed_block, T, hulls=False))
    first = plan(holed_block, T, "suction", rays)[0]
    again = plan(holed_block, T, "suction", rays, avoid=[first.point])
    assert again and all(np.linalg.norm(p.point - first.point) > AVOID_RADIUS for p in again)


@pytest.mark.parametrize("kind", ["suction", "parallel_jaw"])
def test_the_planner_casts_every_ray_the_simulator_will(holed_block, kind):
    """The simulator sweeps the tool's exact outline; a planner that cast only the grown one
    let a wall's 10 mm rim pass between its rays (oracle jaw picks that collided)."""
    T = _lying(holed_block)
    cast = []
    inner = MeshRays(placed(holed_block, T, hulls=kind != "suction"))

    def rays(origins, directions):
        cast.append(np.asarray(origins))
        return inner(origins, directions)

    pick = plan(holed_block, T, kind, rays, limit=1)[0]
    R = pick.tool_frame()
    outline = DEFAULT_GRIPPER.suction_outline() if kind == "suction" else DEFAULT_GRIPPER.jaw_outline(pick.width)
    sim = pick.point - pick.approach * DEFAULT_GRIPPER.start_distance + outline @ R.T
    origins = np.concatenate(cast)
    assert all(np.min(np.linalg.norm(origins - o, axis=1)) < 1e-12 for o in sim)


def test_a_cup_beside_a_wall_of_the_part_itself_is_not_planned(holed_block):
    """The low top (z 12 mm, x 5..30) meets the high part's 12 mm wall at x 5. Planned on a pose
    that may be 2 mm off, a cup whose rim clears the wall but whose grown rim lands on the high
    top is blocked and one farther out is free; on the true pose the first is free too."""
    from scenes.grasps import PLAN_GROW, Pick, _free

    T = _lying(holed_block)
    rays = MeshRays(placed(holed_block, T, hulls=False))
    to_world = T @ invert_transform(holed_block.T_source_obj)

    def free(x_mm, margin):
        point = to_world[:3, :3] @ (np.array([x_mm, 0.0, 12.0]) / 1000) + to_world[:3, 3]
        pick = Pick("suction", point, np.array([0.0, 0.0, -1.0]))
        return bool(_free([pick], rays, DEFAULT_GRIPPER, pose_margin=margin)[0])

    r, grow = 1000 * R_CUP, 1000 * PLAN_GROW
    assert not free(5 + r + grow / 2, PLAN_GROW)  # on a pose that may be 2 mm off
    assert free(5 + r + grow + 0.5, PLAN_GROW)
    assert free(5 + r + grow / 2, 0.0)  # the ground truth: the rim itself clears the wall
    picks = plan(holed_block, T, "suction", rays, limit=1000, pose_margin=PLAN_GROW)
    T_obj_world = invert_transform(T)
    d = _design(holed_block, np.array([p.point for p in picks]) @ T_obj_world[:3, :3].T + T_obj_world[:3, 3])
    low = np.isclose(d[:, 2], 12.0, atol=1e-6)
    assert low.any() and np.all(d[low, 0] >= 5 + r + grow - 0.5)


def test_mesh_rays_give_the_first_hit_over_target_and_obstacles():
    target = trimesh.creation.box(extents=(0.02, 0.02, 0.02))  # x, y, z -0.01..0.01
    lid = trimesh.creation.box(extents=(0.02, 0.02, 0.002))
    lid.apply_translation((-0.011, 0.0, 0.05))  # x -0.021..-0.001, z 0.049..0.051: over the target's left half
    far = trimesh.creation.box(extents=(0.01, 0.01, 0.01))
    far.apply_translation((0.5, 0.0, 0.0))
    below = trimesh.creation.box(extents=(0.04, 0.04, 0.01))
    below.apply_translation((0.0, 0.0, -0.03))  # under the target: a ray that met it does not look further
    origins = np.array([[-0.008, 0, 0.1], [0.005, 0, 0.1], [0.2, 0, 0.1], [0.5, 0, 0.1], [-0.008, 0, 0.0505],
                        [0.03, 0, 0.1]])
    directions = np.tile([0.0, 0.0, -1.0], (len(origins), 1))
    directions[5] = np.array([-0.03, 0.0, -0.09]) / np.linalg.norm([0.03, 0.09])  # slanting onto the target's top
    dist, on_target = MeshRays(target, [lid, far, below])(origins, directions)
    np.testing.assert_allclose(dist, [0.049, 0.09, np.inf, 0.095, 0.0015, np.linalg.norm([0.03, 0.09])],
                               atol=1e-9)  # the lid; the target; nothing; the far box; the lid from inside; the top
    assert on_target.tolist() == [False, True, False, False, False, True]
    whole = trimesh.util.concatenate([target, lid, far, below])  # the same as one mesh of them all
    _, ray, tri = whole.ray.intersects_location(origins, directions, multiple_hits=False)
    assert sorted(ray.tolist()) == [0, 1, 3, 4, 5]
    assert sorted(ray[tri < len(target.faces)].tolist()) == [1, 5]
