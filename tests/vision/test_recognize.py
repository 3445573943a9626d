"""Recognition and scoring end to end, with known answers: one unoccluded holed block seen
head-on is recognised within 2 deg and 2 mm, the trace names the rules applied, the bin is not
taken for a part, the ground truth scores perfectly and the estimate nearly so; bad inputs
raise the documented errors."""

import dataclasses
import json

import numpy as np
import pytest

from binpick.cli import main
from scenes.errors import InputError
from scenes.library import load_part
from scenes.recipe import RigSpec, SceneRecipe
from scenes.transforms import axis_angle_matrix, make_transform, rotation_angle
from sim.drop import Instance
from sim.rig import Quality
from sim.scene_folder import load_scene, render_instances, write_scene
from sim.score import load_poses, poses_document, score_scene
from tree.apparent import Sensor
from tree.compile import compile_tree
from tree.tree_file import save_tree
from vision.maps import compute_maps
from vision.recognize import Model, recognize

TRAY = {"version": 1, "parts": [{"part": "holed_block", "count": 1}], "seed": 7, "bin": {"inner_size": [0.3, 0.2, 0.08]}}


@pytest.fixture(scope="module")
def part():
    return load_part("holed_block")


@pytest.fixture(scope="module")
def tree(part):
    # the default rig's sensor, few observations: a quick compile that still separates the top faces
    return compile_tree(part, Sensor.from_rig(RigSpec()), samples=8)


@pytest.fixture(scope="module")
def scene_dir(part, tmp_path_factory):
    """The block lying on its largest face near the tray's centre, turned 0.4 rad about the
    vertical: the paper's head-on view, no neighbour, lit by all three lights."""
    recipe = SceneRecipe.from_dict(TRAY)
    R = axis_angle_matrix(np.array([0.0, 0.0, 1.0]), 0.4)  # its 24 mm axis (z) up
    lowest = (np.asarray(part.mesh.vertices) @ R.T)[:, 2].min()
    T = make_transform(R, [0.01, -0.005, -lowest])
    scene = render_instances(recipe, [Instance(0, "holed_block", T)], Quality("test", 640, 480, 16, 3),
                             parts={"holed_block": part})
    out = tmp_path_factory.mktemp("scene") / "one"
    write_scene(scene, out)
    return out


@pytest.fixture(scope="module")
def recognised(scene_dir, tree, part):
    scene = load_scene(scene_dir)
    maps = compute_maps(scene.images, scene.cameras, scene.lights, scene.recipe.bin)
    return scene, maps, recognize(maps, scene.cameras[0], tree, part, scene.recipe.bin)


def test_a_lone_part_seen_head_on_is_recognised_within_2_deg_and_2_mm(recognised, part):
    scene, maps, rec = recognised
    assert len(rec.detections) == 1  # the floor and walls are set aside, the part's side face merged
    d = rec.detections[0]
    truth = scene.instances[0].T_cam_obj[0]
    turn = min(np.degrees(rotation_angle(d.T_cam_obj[:3, :3].T @ truth[:3, :3] @ S)) for S in part.symmetry.rotations())
    assert turn < 2.0
    assert np.linalg.norm(d.T_cam_obj[:3, 3] - truth[:3, 3]) < 0.002
    assert 0.3 < d.score <= 1.0
    # the region it came from is the part's
    ids = scene.truths[0].instances[maps.labels == d.region]
    assert np.mean(ids == 0) > 0.95


def test_the_trace_names_the_rules_applied(recognised, tree):
    _, _, rec = recognised
    trace = rec.detections[0].trace
    nodes = [s for s in trace if "node" in s]
    tree_rules = {n.rule for n in tree.root.nodes() if n.kind in ("split", "compare")}
    assert nodes and all(s["rule"] in tree_rules for s in nodes if s["node"] in ("split", "compare"))
    assert nodes[-1]["node"] in ("leaf", "guess")
    steps = [s["step"] for s in trace if "step" in s]
    assert steps == ["determination", "verification"]
    split = next(s for s in nodes if s["node"] == "split")
    assert split["went"] == ("below" if split["value"] < split["threshold"] else "above")
    json.dumps(trace)  # a trace is plain JSON


def test_the_ground_truth_scores_perfectly_and_the_estimate_nearly(recognised, scene_dir, tree, part):
    scene, maps, rec = recognised
    doc = poses_document(rec, scene_dir, scene, tree, maps.labels, strategy="height")
    scores = score_scene(scene, doc, {"holed_block": part}, trees={"holed_block": tree})
    row = scores["parts"]["holed_block"]["visible>=0.1"]
    assert row["targets"] == 1 and row["AR_MSSD"] == 1.0 and row["AR_MSPD"] == 1.0 and row["AR_VSD"] > 0.8
    det = scores["detections"][0]
    assert det["source_instance"] == 0 and det["correct"] and det["attitude_right"]
    # the truth itself, as a poses file: zero error, recall 1 at every threshold
    gt = dict(doc, detections=[dict(doc["detections"][0], T_cam_obj=scene.instances[0].T_cam_obj[0].tolist())])
    perfect = score_scene(scene, gt, {"holed_block": part})
    row = perfect["parts"]["holed_block"]["visible>=0.1"]
    assert row["AR"] == 1.0 and row["ADD_recall"] == 1.0 and row["ADD-S_recall"] == 1.0
    assert perfect["detections"][0]["rotation_error_deg"] < 1e-5
    assert perfect["detections"][0]["translation_error_mm"] < 1e-6


def test_bad_inputs_raise_the_documented_errors(recognised, tree, scene_dir, tmp_path):
    scene, maps, _ = recognised
    with pytest.raises(InputError, match="compiled for part 'holed_block'"):
        Model(tree, load_part("l_bracket"))
    with pytest.raises(InputError, match="verify: 'fancy'"):
        recognize(maps, scene.cameras[0], tree, load_part("holed_block"), scene.recipe.bin, verify_mode="fancy")
    with pytest.raises(InputError, match="strategy: 'random'"):
        recognize(maps, scene.cameras[0], tree, load_part("holed_block"), scene.recipe.bin, strategy="random")
    bad = tmp_path / "poses.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="cannot be read as JSON"):
        load_poses(bad, scene_dir)
    bad.write_text(json.dumps({"schema": "binpick.poses/1", "scene_sha256": "0" * 64, "detections": []}))
    with pytest.raises(InputError, match="made from another scene"):
        load_poses(bad, scene_dir)


def test_recognize_and_score_from_the_command_line(scene_dir, tree, tmp_path, capsys):
    tree_file = tmp_path / "tree.json"
    save_tree(tree, tree_file)
    poses = tmp_path / "poses.json"
    assert main(["recognize", str(scene_dir), "--tree", str(tree_file), "--out", str(poses)]) == 0
    doc = json.loads(poses.read_text())
    assert doc["schema"] == "binpick.poses/1" and len(doc["detections"]) == 1
    assert {"T_cam_obj", "T_world_obj", "score", "trace", "obstacles", "region_pixels"} <= set(doc["detections"][0])
    scores = tmp_path / "scores.json"
    assert main(["score", str(scene_dir), "--poses", str(poses), "--tree", str(tree_file), "--out", str(scores)]) == 0
    assert json.loads(scores.read_text())["parts"]["holed_block"]["visible>=0.1"]["AR_MSSD"] == 1.0
    out = capsys.readouterr().out
    assert "AR" in out and "representative attitude right 1 of 1" in out
    # a tree for a part the scene does not hold: one line, exit 2
    other = tmp_path / "other.json"
    save_tree(dataclasses.replace(tree, part={"name": "gear", "mesh_sha256": "0" * 64, "faces": 3}), other)
    assert main(["recognize", str(scene_dir), "--tree", str(other), "--out", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "does not hold" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.json").exists()
