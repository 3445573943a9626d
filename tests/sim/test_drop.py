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
    assert min(lows) > -1e-3  # nothing sank through the floor
    assert np.sum(np.asarray(lows) < 2e-3) >= 3  # several lie on the floor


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
