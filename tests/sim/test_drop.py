"""Dropping a pile: it settles inside the bin, and the same recipe gives the same bits."""

import json
import subprocess
import sys

import numpy as np
import pytest

from scenes.recipe import PartCount, SceneRecipe
from sim.drop import drop

RECIPE = SceneRecipe(parts=(PartCount("holed_block", 8), PartCount("l_bracket", 4)), seed=3)


@pytest.fixture(scope="module")
def result():
    return drop(RECIPE)


def test_pile_settles_inside_the_bin_without_interpenetration(result):
    assert result.ok, result.failures
    assert result.settled and result.all_inside
    assert result.max_penetration < 1e-3
    assert len(result.instances) == 12
    assert sorted(i.part for i in result.instances) == ["holed_block"] * 8 + ["l_bracket"] * 4
    lx, ly, h = RECIPE.bin.inner_size
    for inst in result.instances:
        T = inst.T_world_obj
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6)
        assert abs(T[0, 3]) < lx / 2 and abs(T[1, 3]) < ly / 2 and 0 < T[2, 3] < h


def test_settled_parts_rest_on_something(result):
    """Every part's lowest point is near the floor or near another part: nothing floats."""
    from scenes.library import load_part

    lows = []
    for inst in result.instances:
        v = load_part(inst.part).mesh.vertices @ inst.T_world_obj[:3, :3].T + inst.T_world_obj[:3, 3]
        lows.append(v[:, 2].min())
    # hulls are shrunk by pybullet's 1 mm margin, so faces rest on the floor itself; an edge
    # or corner on the floor sinks by up to (sqrt(2) - 1) or (sqrt(3) - 1) mm, since the
    # margin rounds the shrunk hull's corners
    assert min(lows) > -(np.sqrt(3) - 1) * 1e-3 - 1e-4
    assert np.sum(np.abs(np.asarray(lows)) < 3e-4) >= 3  # several lie on it, not above it


def test_same_recipe_same_bits_in_process(result):
    again = drop(RECIPE)
    assert json.dumps(again.ground_truth()) == json.dumps(result.ground_truth())


def test_same_recipe_same_bits_across_processes(result, tmp_path):
    script = (
        "import json, sys\n"
        "from scenes.recipe import SceneRecipe\n"
        "from sim.drop import drop\n"
        "r = SceneRecipe.from_json(sys.stdin.read())\n"
        "print(json.dumps(drop(r).ground_truth()))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], input=RECIPE.to_json(), capture_output=True,
                         text=True, check=True).stdout
    assert json.loads(out) == json.loads(json.dumps(result.ground_truth()))
    assert out.strip() == json.dumps(result.ground_truth())


def test_other_seed_other_pile(result):
    other = drop(RECIPE.replace(seed=4))
    a = np.array([i.T_world_obj for i in result.instances])
    b = np.array([i.T_world_obj for i in other.instances])
    assert not np.allclose(a, b)


def test_pose_speeds_known_answer():
    from scenes.transforms import axis_angle_matrix, make_transform
    from sim.drop import pose_speeds

    before = np.stack([np.eye(4), np.eye(4)])
    after = np.stack([make_transform(np.eye(3), [0.003, 0.004, 0.0]),
                      make_transform(axis_angle_matrix([1, 1, 0], 0.02), [0, 0, 0])])
    lin, ang = pose_speeds(before, after, 0.5)
    np.testing.assert_allclose(lin, [0.01, 0.0], atol=1e-15)
    np.testing.assert_allclose(ang, [0.0, 0.04], atol=1e-12)


def test_a_spawned_wave_has_no_two_parts_in_contact():
    from sim.drop import spawn_grid, spawn_wave

    cells, cell = spawn_grid(RECIPE, 0.037)
    n = 2 * len(cells)
    assert cell == pytest.approx(2 * 0.037 * 1.02) and len(cells) == 3 * 2
    poses = spawn_wave(RECIPE, np.full(n, 0.037), 0.2, np.random.default_rng(0), levels=2)
    centres = poses[:, :3, 3]
    d = np.linalg.norm(centres[:, None] - centres[None], axis=-1) + np.eye(n)
    assert d.min() >= 2 * 0.037
    lx, ly, _ = RECIPE.bin.inner_size
    assert np.all(np.abs(centres[:, 0]) <= lx / 2 - 0.037) and np.all(np.abs(centres[:, 1]) <= ly / 2 - 0.037)
    with pytest.raises(ValueError, match=f"a wave holds at most {n} parts, got {n + 1}"):
        spawn_wave(RECIPE, np.full(n + 1, 0.037), 0.2, np.random.default_rng(0), levels=2)


def test_a_pile_that_cannot_settle_is_redropped_then_reported(caplog):
    from scenes.recipe import PhysicsSettings

    recipe = SceneRecipe(parts=(PartCount("holed_block", 4),), seed=0,
                         physics=PhysicsSettings(max_sim_time=0.05, max_attempts=2))
    with caplog.at_level("WARNING", logger="sim.drop"):
        result = drop(recipe)
    assert not result.ok and not result.settled
    assert result.attempt == 1
    assert result.failures == ("attempt 0: not settled after 0.1 s", "attempt 1: not settled after 0.1 s")
    assert "re-dropping with sub-seed [0, 1]" in caplog.text
    assert result.ground_truth()["checks"]["sub_seed"] == [0, 1]


def test_single_hull_user_parts_settle_on_the_floor(tmp_path):
    """A plain box is one convex hull: it must neither sink nor hover."""
    import trimesh

    path = tmp_path / "box.stl"
    trimesh.creation.box((40.0, 30.0, 20.0)).export(path)
    recipe = SceneRecipe(parts=(PartCount(str(path), 6),), seed=1)
    result = drop(recipe)
    assert result.ok, result.failures
    from scenes.library import load_part

    mesh = load_part(str(path)).mesh
    lows = [(mesh.vertices @ i.T_world_obj[:3, :3].T + i.T_world_obj[:3, 3])[:, 2].min() for i in result.instances]
    assert min(lows) > -(np.sqrt(3) - 1) * 1e-3 - 1e-4 and np.sum(np.abs(lows) < 3e-4) >= 2


def test_an_overfull_recipe_is_refused():
    from scenes.errors import InputError

    with pytest.raises(InputError, match=r"--count/recipe: 200 parts of 8.38 L do not fit a 9.0 L bin"):
        drop(SceneRecipe(parts=(PartCount("holed_block", 200),)))


def test_thin_plates_get_substeps_and_stay_in_the_bin(tmp_path):
    """A 2 mm plate falling edge-first crossed the floor in one 1/240 s step."""
    import trimesh

    from scenes.library import load_part
    from sim.drop import substeps_for

    path = tmp_path / "plate.stl"
    trimesh.creation.box((60.0, 40.0, 2.0)).export(path)
    plate = load_part(str(path))
    assert substeps_for([plate]) == 4 and substeps_for([load_part("holed_block")]) == 1
    result = drop(SceneRecipe(parts=(PartCount(str(path), 10),), seed=0))
    assert result.ok and result.attempt == 0 and result.substeps == 4, result.failures
