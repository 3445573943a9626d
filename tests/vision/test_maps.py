"""All maps of a rendered scene, their scores against ground truth, and binpick maps."""

import json
import subprocess
import sys

import numpy as np
import pytest

from scenes.errors import InputError
from scenes.recipe import PartCount, RigSpec, SceneRecipe
from sim.scene_folder import render_scene, write_scene
from vision.evaluate import evaluate_maps
from vision.maps import compute_maps, depth_range, light_directions

# a low light zenith: most of the pile is then lit by all three lights
RECIPE = SceneRecipe(parts=(PartCount("holed_block", 6),), seed=5, rig=RigSpec(light_zenith_deg=20.0))


@pytest.fixture(scope="module")
def scene():
    return render_scene(RECIPE, "preview")


def test_maps_of_a_scene_match_its_ground_truth(scene):
    maps = compute_maps(scene.images, scene.cameras, scene.lights, scene.recipe.bin)
    m = evaluate_maps(maps, scene.truths, scene.instances)
    needle = m["needle"][0]
    assert needle["solved_of_lit3_parts"] > 0.85
    assert needle["error_deg_parts"]["median"] < 4.0
    assert m["edges"]["recall"] > 0.7
    assert m["depth"]["coverage_of_parts"] > 0.6 and m["depth"]["error_mm_parts"]["median"] < 10.0
    assert m["regions"]["count"] >= 6
    # a map is deterministic
    again = compute_maps(scene.images, scene.cameras, scene.lights, scene.recipe.bin)
    assert np.array_equal(again.labels, maps.labels) and np.array_equal(again.depth, maps.depth, equal_nan=True)


def test_depth_range_brackets_the_bin(scene):
    near, far = depth_range(scene.cameras[0], scene.recipe.bin)
    d = scene.truths[0].depth[scene.truths[0].instances >= 0]
    assert near < d.min() and d.max() < far


def test_point_lights_and_bad_shapes_are_refused(scene):
    from sim.rig import Light

    point = Light("p", "point", np.array([0, 0, 1.0]), 1.0, position=np.array([0, 0, 1.0]))
    with pytest.raises(InputError, match="needs directional"):
        light_directions(scene.cameras[0], [point])
    with pytest.raises(InputError, match=r"expected \(2, 3, H, W\)"):
        compute_maps(scene.images[:1], scene.cameras, scene.lights, scene.recipe.bin)


def test_binpick_maps_writes_maps_scores_and_pictures(scene, tmp_path):
    folder = write_scene(scene, tmp_path / "scene")
    out = tmp_path / "maps"
    proc = subprocess.run([sys.executable, "-m", "binpick", "maps", str(folder), "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "needle map (part pixels): error median" in proc.stdout
    assert sorted(p.name for p in out.iterdir()) == sorted(["maps.npz", "regions.json", "maps.png", "needles.png",
                                                            "metrics.json"])
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["needle"][0]["solved_of_lit3"] > 0.9
    with np.load(out / "maps.npz") as z:
        assert z["depth"].shape == (120, 160) and z["cam0_normals"].shape == (120, 160, 3)
    bad = subprocess.run([sys.executable, "-m", "binpick", "maps", str(tmp_path / "nowhere"), "--out",
                          str(tmp_path / "m2")], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "not a folder" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
