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
from scenes.recipe import SceneRecipe
from scenes.transforms import axis_angle_matrix, make_transform, rotation_angle
from sim.drop import Instance
from sim.rig import Quality
from sim.scene_folder import load_scene, render_instances, write_scene
from sim.score import encode_mask, load_poses, poses_document, pool_scores, score_scene
from tree.tree_file import save_tree
from vision.maps import compute_maps
from vision.recognize import MIN_SCORE, Model, recognize

TRAY = {"version": 1, "parts": [{"part": "holed_block", "count": 1}], "seed": 7,
        "bin": {"inner_size": [0.3, 0.2, 0.08]}}


@pytest.fixture(scope="module")
def part():
    return load_part("holed_block")


@pytest.fixture(scope="module")
def tree(default_trees):
    # the default rig's sensor, few observations: a quick compile that still separates the top faces
    return default_trees["holed_block"]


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
    assert 0.3 < d.checked <= 1.0 and d.checked / 2 <= d.score <= d.checked
    # its confidence: the verification's score less half its runner-up (the best answer elsewhere)
    ver = next(t for t in d.trace if t.get("step") == "verification")
    assert d.checked == ver["score"] and 0.0 <= ver["runner_up"] <= d.checked
    assert d.score == d.checked - ver["runner_up"] / 2 and d.to_dict()["check_score"] == d.checked
    # the region it came from is the part's
    ids = scene.truths[0].instances[maps.labels == d.region]
    assert np.mean(ids == 0) > 0.95


def test_the_trace_names_the_rules_applied(recognised, tree, part):
    from vision.features import region_description
    from vision.recognize import SceneRegions, bin_regions, brothers_of

    scene, maps, rec = recognised
    d = rec.detections[0]
    trace = d.trace
    nodes = [s for s in trace if "node" in s]
    assert [s["step"] for s in trace if "step" in s] == ["determination", "verification"]
    json.dumps(trace)  # a trace is plain JSON
    # walk the tree again with the region's own features: the trace must name the nodes passed
    cam = scene.cameras[0]
    regions = SceneRegions(maps, cam)
    on_bin = bin_regions(regions, scene.recipe.bin, part_height=float(np.min(part.mesh.extents)))
    candidates = [r.label for r in maps.regions if r.label not in on_bin and r.area >= tree.sensor.min_face_pixels]
    model = Model(tree, part)
    brothers = brothers_of(regions, d.region, candidates, model.span)
    by_label = {r.label: r for r in maps.regions}
    features = region_description(maps.labels, [by_label[d.region]] + [by_label[b] for b in brothers], d.region,
                                  maps.needles[0].normals, maps.depth, cam.K, model.egi)
    node, walked = tree.root, []
    for step in nodes:
        if node.kind == "split":
            assert step == {**step, "node": "split", "rule": node.rule, "component": node.component,
                            "threshold": node.threshold}
            walked.append(node.rule)
            node = node.route(features)
        elif node.kind == "compare":
            assert step["node"] == "compare" and step["rule"] == node.rule
            walked.append(node.rule)
            node = node.children[int(step["went"].split()[-1])]
    assert walked and node.kind == "leaf" and nodes[-1] == {"node": "leaf",
                                                            "attitudes": [f"S{a + 1}" for a in node.attitudes]}
    assert d.tree_attitude in node.attitudes


def test_the_ground_truth_scores_perfectly_and_the_estimate_nearly(recognised, scene_dir, tree, part):
    scene, maps, rec = recognised
    doc = poses_document(rec, scene_dir, scene, tree, maps.labels, strategy="height")
    scores = score_scene(scene, doc, {"holed_block": part}, trees={"holed_block": tree})
    row = scores["parts"]["holed_block"]["visible>=0.1"]
    assert row["targets"] == 1 and row["AR_MSSD"] == 1.0 and row["AR_MSPD"] == 1.0 and row["AR_VSD"] > 0.8
    det = scores["detections"][0]
    assert det["source_instance"] == 0 and det["correct"] and det["attitude_right"]
    assert det["score"] == rec.detections[0].score and det["check_score"] == rec.detections[0].checked
    # the detection's attitude is the one its pose shows, the truth's; another class's is wrong
    d = rec.detections[0]
    assert tree.groups_seen(d.T_cam_obj[:3, :3], d.T_cam_obj[:3, 3]) == {d.attitude}
    truth = scene.instances[0].T_cam_obj[0]
    assert d.attitude in tree.groups_seen(truth[:3, :3], truth[:3, 3], part.symmetry.rotations())
    other = next(g["index"] for g in tree.groups if tree.attitude_key(g["index"]) != tree.attitude_key(d.attitude))
    wrong = dict(doc, detections=[dict(doc["detections"][0], attitude=other)])
    assert not score_scene(scene, wrong, {"holed_block": part}, trees={"holed_block": tree})["detections"][0][
        "attitude_right"]
    # the truth itself, as a poses file: zero error, recall 1 at every threshold
    gt = dict(doc, detections=[dict(doc["detections"][0], T_cam_obj=scene.instances[0].T_cam_obj[0].tolist())])
    perfect = score_scene(scene, gt, {"holed_block": part})
    row = perfect["parts"]["holed_block"]["visible>=0.1"]
    assert row["AR"] == 1.0 and row["ADD_recall"] == 1.0 and row["ADD-S_recall"] == 1.0
    assert perfect["detections"][0]["rotation_error_deg"] < 1e-5
    assert perfect["detections"][0]["translation_error_mm"] < 1e-6


def test_the_poses_do_not_depend_on_the_number_of_workers(recognised, tree, part):
    scene, maps, _ = recognised
    one, two = (recognize(maps, scene.cameras[0], tree, part, scene.recipe.bin, workers=n) for n in (1, 2))
    assert len(one.detections) == len(two.detections) > 0
    for a, b in zip(one.detections, two.detections):
        assert np.array_equal(a.T_cam_obj, b.T_cam_obj) and a.score == b.score and a.region == b.region


def test_the_poses_do_not_depend_on_the_confidence(recognised, tree, part, monkeypatch):
    # the thresholds and the merging compare the verification's score: a confidence of half of
    # it gives the same poses, regions and refusals
    import vision.recognize as recognition

    scene, maps, rec = recognised
    monkeypatch.setattr(recognition, "confidence", lambda score, runner_up: score / 2)
    halved = recognize(maps, scene.cameras[0], tree, part, scene.recipe.bin)
    assert len(halved.detections) == len(rec.detections) > 0
    for a, b in zip(rec.detections, halved.detections):
        assert np.array_equal(a.T_cam_obj, b.T_cam_obj) and a.regions == b.regions and a.checked == b.checked
        assert b.score == b.checked / 2
    assert [(r.region, r.reason, r.kind) for r in rec.rejections] == \
        [(r.region, r.reason, r.kind) for r in halved.rejections]


def test_one_part_read_from_two_regions_keeps_the_better_verified():
    from vision.recognize import Detection, suppress

    box = np.array([[sx, sy, sz] for sx in (-0.05, 0.05) for sy in (-0.02, 0.02) for sz in (-0.01, 0.01)])
    T = make_transform(np.eye(3), [0.0, 0.0, 0.5])
    # a: the better verified, less confident (an ambiguous region); b: the more confident
    a = Detection("p", T, 0.35, 1, 0, False, [], (1,), check_score=0.6)
    b = Detection("p", T.copy(), 0.5, 2, 0, False, [], (2,), check_score=0.5)
    far = Detection("p", make_transform(np.eye(3), [0.2, 0.0, 0.5]), 0.9, 3, 0, False, [], (3,), check_score=0.9)
    kept, merged = suppress([b, a, far], 0.11, box, np.eye(3)[None])
    assert kept == [far, a] and merged == [(b, a)]


def test_a_pose_the_maps_barely_support_is_reported_as_a_region_not_read(recognised, tree, part, scene_dir):
    scene, maps, rec = recognised
    best = rec.detections[0]
    assert best.checked >= MIN_SCORE  # the threshold is on the verification's score, not the confidence
    # asked for more support than the pose has: the region is reported, with the score and the trace
    strict = recognize(maps, scene.cameras[0], tree, part, scene.recipe.bin, min_score=min(1.0, best.checked + 1e-6))
    assert best.region not in [d.region for d in strict.detections]
    why = next(r for r in strict.rejections if r.region == best.region)
    assert f"scored {best.checked:.3f}, under the" in why.reason and "hypotheses" in why.reason
    assert why.trace[-1].get("step") == "verification" and why.trace[-1]["score"] == best.checked
    assert why.kind == "unread"
    # ... and scored, the block is a target whose region was read and refused
    doc = poses_document(strict, scene_dir, scene, tree, maps.labels, strategy="height")
    assert doc["region_map"] and next(r for r in doc["rejections"] if r["region"] == best.region)["region_pixels"]
    counts = score_scene(scene, doc, {"holed_block": part})["parts"]["holed_block"]["visible>=0.1"]["outcomes"]
    assert counts == {"found": 0, "wrong_pose": 0, "not_read": 1, "outside_regions": 0, "not_tried": 0}
    for bad in (-0.1, 1.5, "high", True):
        with pytest.raises(InputError, match="min_score"):
            recognize(maps, scene.cameras[0], tree, part, scene.recipe.bin, min_score=bad)


def test_bad_inputs_raise_the_documented_errors(recognised, tree, scene_dir, tmp_path):
    scene, maps, _ = recognised
    with pytest.raises(InputError, match="compiled for part 'holed_block'"):
        Model(tree, load_part("l_bracket"))
    with pytest.raises(InputError, match="verify: 'fancy'"):
        recognize(maps, scene.cameras[0], tree, load_part("holed_block"), scene.recipe.bin, verify_mode="fancy")
    with pytest.raises(InputError, match="strategy: 'random'"):
        recognize(maps, scene.cameras[0], tree, load_part("holed_block"), scene.recipe.bin, strategy="random")
    with pytest.raises(InputError, match="workers: 0; expected a whole number"):
        recognize(maps, scene.cameras[0], tree, load_part("holed_block"), scene.recipe.bin, workers=0)
    bad = tmp_path / "poses.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="cannot be read as JSON"):
        load_poses(bad, scene_dir)
    bad.write_text(json.dumps({"schema": "binpick.poses/1", "scene_sha256": "0" * 64, "detections": []}))
    with pytest.raises(InputError, match="made from another scene"):
        load_poses(bad, scene_dir)
    from sim.score import scene_digest

    bad.write_text(json.dumps({"schema": "binpick.poses/1", "scene_sha256": scene_digest(scene_dir), "detections": [],
                               "rejections": [3]}))
    with pytest.raises(InputError, match="'rejections' is not a list of refused regions"):
        load_poses(bad, scene_dir)
    detection = {"part": "holed_block", "score": 0.4, "check_score": "high", "T_cam_obj": np.eye(4).tolist()}
    bad.write_text(json.dumps({"schema": "binpick.poses/1", "scene_sha256": scene_digest(scene_dir),
                               "detections": [detection]}))
    with pytest.raises(InputError, match="detection 0: check_score 'high'; expected a finite verification score"):
        load_poses(bad, scene_dir)


def test_recognize_and_score_from_the_command_line(scene_dir, tree, tmp_path, capsys):
    tree_file = tmp_path / "tree.json"
    save_tree(tree, tree_file)
    poses = tmp_path / "poses.json"
    assert main(["recognize", str(scene_dir), "--tree", str(tree_file), "--out", str(poses), "--workers", "1"]) == 0
    doc = json.loads(poses.read_text())
    assert doc["schema"] == "binpick.poses/1" and len(doc["detections"]) == 1
    assert {"T_cam_obj", "T_world_obj", "score", "trace", "obstacles", "region_pixels"} <= set(doc["detections"][0])
    assert doc["region_map"]
    scores = tmp_path / "scores.json"
    assert main(["score", str(scene_dir), "--poses", str(poses), "--tree", str(tree_file), "--out", str(scores)]) == 0
    assert json.loads(scores.read_text())["parts"]["holed_block"]["visible>=0.1"]["AR_MSSD"] == 1.0
    picture = tmp_path / "rec.png"
    assert main(["score", str(scene_dir), "--poses", str(poses), "--figure", str(picture)]) == 0
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out = capsys.readouterr().out
    assert "AR" in out and "representative attitude right 1 of 1" in out
    assert "targets found 1, wrong pose 0, not read 0, outside regions 0, not tried 0" in out
    # a tree for a part the scene does not hold: one line, exit 2
    other = tmp_path / "other.json"
    save_tree(dataclasses.replace(tree, part={"name": "gear", "mesh_sha256": "0" * 64, "faces": 3}), other)
    assert main(["recognize", str(scene_dir), "--tree", str(other), "--out", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "does not hold" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.json").exists()
    with pytest.raises(SystemExit) as stop:  # argparse: usage and one error line, exit 2
        main(["recognize", str(scene_dir), "--tree", str(tree_file), "--out", str(tmp_path / "x.json"),
              "--workers", "0"])
    assert stop.value.code == 2 and "--workers: 0 is not a positive integer" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()


def test_export_bop_writes_the_layout_in_millimetres(recognised, scene_dir, tree, tmp_path):
    import cv2

    from sim.bop import export_bop

    scene, maps, rec = recognised
    poses = tmp_path / "poses.json"
    poses.write_text(json.dumps(poses_document(rec, scene_dir, scene, tree, maps.labels, strategy="height")))
    out = tmp_path / "bop"
    summary = export_bop([scene_dir], out, poses=[poses])
    assert summary["obj_ids"] == {"holed_block": 1} and summary["results"] == 1
    gt = json.loads((out / "test" / "000001" / "scene_gt.json").read_text())
    T = scene.instances[0].T_cam_obj[1]
    assert np.allclose(gt["1"][0]["cam_t_m2c"], T[:3, 3] * 1e3)
    assert np.allclose(gt["1"][0]["cam_R_m2c"], T[:3, :3].ravel())
    cam = json.loads((out / "test" / "000001" / "scene_camera.json").read_text())["0"]
    assert np.allclose(cam["cam_K"], scene.cameras[0].K.ravel()) and cam["depth_scale"] == 0.1
    depth = cv2.imread(str(out / "test" / "000001" / "depth" / "000000.png"), cv2.IMREAD_UNCHANGED)
    z = scene.truths[0].depth
    assert depth.dtype == np.uint16 and abs(depth[240, 320] * 0.1 - z[240, 320] * 1e3) <= 0.05
    info = json.loads((out / "models" / "models_info.json").read_text())["1"]
    assert info["size_x"] == pytest.approx(60.0) and "symmetries_discrete" not in info  # the block has none
    rows = (out / "binpick_bop-test.csv").read_text().splitlines()
    assert rows[0] == "scene_id,im_id,obj_id,score,R,t,time" and rows[1].startswith("1,0,1,")
    assert np.allclose([float(x) for x in rows[1].split(",")[5].split()], rec.detections[0].T_cam_obj[:3, 3] * 1e3,
                       atol=1e-5)
    doc = json.loads(poses.read_text())
    assert float(rows[1].split(",")[6]) == pytest.approx(doc["seconds"] + doc.get("maps_seconds", 0.0), abs=1e-3)
    # per image: the visible mask, its box and pixel count, and the visible fraction, for both cameras
    info = json.loads((out / "test" / "000001" / "scene_gt_info.json").read_text())
    for c in (0, 1):
        mask = cv2.imread(str(out / "test" / "000001" / "mask_visib" / f"{c:06d}_000000.png"), cv2.IMREAD_UNCHANGED)
        truth = scene.truths[c].instances == 0
        assert np.array_equal(mask > 0, truth)
        v, u = np.nonzero(truth)
        row = info[str(c)][0]
        assert row["bbox_visib"] == [u.min(), v.min(), u.max() - u.min(), v.max() - v.min()]
        assert row["px_count_visib"] == truth.sum() and row["visib_fract"] == scene.instances[0].visible_fraction[c]
        bx, by, bw, bh = row["bbox_obj"]  # the whole silhouette's box holds the visible one
        assert bx <= u.min() + 1 and by <= v.min() + 1 and bx + bw >= u.max() - 1 and by + bh >= v.max() - 1
    assert json.loads((out / "test_targets_bop19.json").read_text()) == [
        {"scene_id": 1, "im_id": 0, "obj_id": 1, "inst_count": 1}, {"scene_id": 1, "im_id": 1, "obj_id": 1,
                                                                     "inst_count": 1}]
    assert (out / "models_eval" / "obj_000001.ply").read_bytes().startswith(b"ply\nformat ascii")
    # an earlier export is replaced whole; a folder that is not one is refused, untouched
    export_bop([scene_dir], out)
    assert not (out / "binpick_bop-test.csv").exists()
    other = tmp_path / "mine"
    other.mkdir()
    (other / "keep.txt").write_text("x")
    with pytest.raises(InputError, match="not a binpick BOP export"):
        export_bop([scene_dir], other)
    assert (other / "keep.txt").read_text() == "x"


def _neighbour_scene():
    """A camera 0.8 m over the floor, a detection's own region (1) and a neighbour's face (2),
    both 30 mm above the floor, the detection's part at (-0.02, 0, 0.03)."""
    from types import SimpleNamespace

    from sim.rig import Camera, intrinsics, look_at
    from vision.recognize import Detection, SceneRegions

    K = intrinsics(160, 120, 30.0)
    cam = Camera("c", 160, 120, K, look_at((0.0, 0.0, 0.8), (0.0, 0.0, 0.0)))
    labels = np.zeros((120, 160), dtype=np.int32)
    labels[50:70, 90:110] = 2  # a neighbour's face, 30 mm above the floor
    labels[50:70, 40:60] = 1  # the detection's own region
    depth = np.full((120, 160), 0.77, dtype=np.float32)
    maps = SimpleNamespace(labels=labels, depth=depth)
    T_world_obj = make_transform(np.eye(3), [-0.02, 0.0, 0.03])
    det = Detection("p", cam.T_cam_world @ T_world_obj, 0.9, 1, 0, False, [], (1,))
    v, u = np.nonzero(labels == 2)
    rays = np.stack([u, v, np.ones(len(u))], axis=1) @ np.linalg.inv(K).T * 0.77
    neighbour = rays @ cam.T_world_cam[:3, :3].T + cam.T_world_cam[:3, 3]  # world points of region 2
    return SceneRegions(maps, cam), det, T_world_obj, neighbour


def test_obstacles_are_dodecagonal_prisms_around_the_neighbours_points():
    from vision.world_model import obstacles

    regions, det, _, neighbour = _neighbour_scene()
    (prism,) = obstacles(det, regions, [1, 2], diameter=0.2)
    assert prism["region"] == 2 and prism["z_min"] == 0.0 and prism["z_max"] == pytest.approx(0.03, abs=1e-6)
    corners = np.array(prism["footprint_xy"])
    assert corners.shape == (12, 2)
    # every point of the neighbour lies inside the dodecagon (a convex polygon, corners in order)
    pts = neighbour[:, :2]
    edges = np.roll(corners, -1, axis=0) - corners
    cross = edges[:, 0][None] * (pts[:, None, 1] - corners[None, :, 1]) - edges[:, 1][None] * (
        pts[:, None, 0] - corners[None, :, 0])
    assert (np.all(cross >= -1e-9, axis=1) | np.all(cross <= 1e-9, axis=1)).all()
    # nothing around it but its own region: no obstacle
    assert obstacles(det, regions, [1], diameter=0.2) == []


def test_a_long_regions_dodecagon_keeps_its_shape():
    """The footprint's sides lie on the points' supporting lines: a 100 x 10 mm strip keeps its
    extents (a regular dodecagon around it was about 100 mm across every way). Fewer than 3
    sides are refused."""
    from vision.world_model import _dodecagon, obstacles

    strip = np.array([[-0.05, -0.005], [0.05, -0.005], [0.05, 0.005], [-0.05, 0.005]])
    corners = _dodecagon(strip, 12)
    assert corners.shape == (12, 2)
    assert np.ptp(corners, axis=0) == pytest.approx([0.1, 0.01], abs=1e-9)
    with pytest.raises(InputError, match="sides=2; expected at least 3"):
        obstacles(None, None, [], 0.1, sides=2)


def test_a_region_on_the_detections_own_surface_is_no_obstacle():
    """A face of the part that no brother test took (cut off by a shadow) is the part itself:
    no prism stands on it. The same face off the part's surface is an obstacle."""
    from vision.verify import explained
    from vision.world_model import OWN_SHARE, obstacles

    regions, det, T_world_obj, neighbour = _neighbour_scene()
    own = neighbour - T_world_obj[:3, 3]  # object frame (the pose does not turn)
    assert np.allclose(own[:, 2], 0.0, atol=1e-6)
    xs, ys = np.meshgrid(np.linspace(own[:, 0].min(), own[:, 0].max(), 25),
                         np.linspace(own[:, 1].min(), own[:, 1].max(), 25))
    plate = np.c_[xs.ravel(), ys.ravel(), np.zeros(xs.size)]  # the part's top face, under region 2's points
    up = np.tile([0.0, 0.0, 1.0], (len(plate), 1))
    assert obstacles(det, regions, [1, 2], diameter=0.2, surface=(plate, up)) == []
    # 10 mm lower (the part's face is not where the region is): the region is a neighbour
    (prism,) = obstacles(det, regions, [1, 2], diameter=0.2, surface=(plate - [0.0, 0.0, 0.01], up))
    assert prism["region"] == 2
    # a face that reaches under only a fifth of the region: under the share, still a neighbour
    part = plate[plate[:, 0] < np.quantile(own[:, 0], 0.2)]
    assert 0.0 < explained(det.T_cam_obj, regions.points(2, limit=500), part, up[:len(part)]) < OWN_SHARE
    (prism,) = obstacles(det, regions, [1, 2], diameter=0.2, surface=(part, up[:len(part)]))
    assert prism["region"] == 2


def test_the_recognition_picture_outlines_each_detection_in_its_colour():
    from vision.figures import recognition_picture

    bg = np.full((60, 80, 3), 200, dtype=np.uint8)
    right, wrong = np.zeros((60, 80), bool), np.zeros((60, 80), bool)
    right[10:30, 10:30] = True
    wrong[30:50, 45:70] = True
    img = recognition_picture(bg, [right, wrong], correct=[True, False], scores=[0.9, 0.2])
    assert img.shape == bg.shape and img.dtype == np.uint8
    green = (img[..., 1] > 180) & (img[..., 0] < 120)
    red = (img[..., 0] > 180) & (img[..., 1] < 120)
    assert green[5:35, 5:35].any() and not green[:, 40:].any()
    assert red[25:55, 40:75].any() and not red[:, :35].any()


def test_the_top_5_is_ranked_by_the_confidence_and_by_the_verification_score():
    # six detections: the two wrong ones are the best verified, and the least confident
    dets = [{"part": "p", "score": sc, "check_score": ch, "correct": ok}
            for sc, ch, ok in ((0.5, 0.5, True), (0.45, 0.5, True), (0.4, 0.45, True), (0.35, 0.4, True),
                               (0.2, 0.9, False), (0.1, 0.8, False))]
    pooled = pool_scores([{"parts": {}, "detections": dets}], "p")
    assert pooled["top5_correct"] == 0.8 and pooled["top5_correct_by_check"] == 0.6
    # a poses file without check_score ranks by its score both ways
    old = [{k: v for k, v in d.items() if k != "check_score"} for d in dets]
    pooled = pool_scores([{"parts": {}, "detections": old}], "p")
    assert pooled["top5_correct"] == pooled["top5_correct_by_check"] == 0.8


def test_placed_instances_must_be_numbered_in_order(part):
    recipe = SceneRecipe.from_dict(TRAY)
    with pytest.raises(InputError, match="expected 0, 1, ... in order"):
        render_instances(recipe, [Instance(1, "holed_block", np.eye(4))], Quality("t", 64, 48, 4, 3),
                         parts={"holed_block": part})


@pytest.fixture(scope="module")
def two_blocks(part, tmp_path_factory):
    """Two blocks side by side in the tray, at 160 x 120."""
    recipe = SceneRecipe.from_dict(dict(TRAY, parts=[{"part": "holed_block", "count": 2}]))
    lowest = -np.asarray(part.mesh.vertices)[:, 2].min()
    poses = [make_transform(axis_angle_matrix(np.array([0.0, 0.0, 1.0]), a), [x, 0.0, lowest])
             for a, x in ((0.3, -0.05), (1.2, 0.05))]
    scene = render_instances(recipe, [Instance(k, "holed_block", T) for k, T in enumerate(poses)],
                             Quality("t", 160, 120, 4, 3), parts={"holed_block": part})
    out = tmp_path_factory.mktemp("scene") / "two"
    write_scene(scene, out)
    return load_scene(out)


def test_scoring_matches_each_estimate_to_its_own_instance_among_several(part, two_blocks):
    """Two blocks side by side: the truth, given in the other order, scores AR 1; an estimate
    moved onto the other block's place is matched to that block, and the first block is then
    missed."""
    scene = two_blocks
    T = [scene.instances[k].T_cam_obj[0] for k in (0, 1)]

    def doc(*poses_and_scores):
        return {"camera": "cam0", "detections": [{"part": "holed_block", "T_cam_obj": P.tolist(), "score": s}
                                                 for P, s in poses_and_scores]}

    both = score_scene(scene, doc((T[1], 0.9), (T[0], 0.8)), {"holed_block": part})["parts"]["holed_block"]
    assert both["visible>=0.1"]["targets"] == 2 and both["visible>=0.1"]["AR"] == 1.0
    one = score_scene(scene, doc((T[1], 0.9), (T[1], 0.8)), {"holed_block": part})["parts"]["holed_block"]
    assert one["visible>=0.1"]["AR_MSSD"] == 0.5  # two estimates of block 1: one matched, block 0 missed


def test_each_target_is_counted_where_it_was_found_or_lost(part, two_blocks, monkeypatch):
    """Block 0 found from its own pixels each time; block 1 given each outcome in turn: a wrong
    pose from its region, its region read and refused, none of it in the region map, all of it
    there but not read as its own; the first that holds counts; a poses file without the region
    map cannot tell the last three apart."""
    import sim.score

    scene = two_blocks
    T = [scene.instances[k].T_cam_obj[0] for k in (0, 1)]
    masks = [scene.truths[0].instances == k for k in (0, 1)]
    turned = T[1].copy()
    turned[:3, :3] = T[1][:3, :3] @ axis_angle_matrix(np.array([1.0, 0.0, 0.0]), np.pi / 2)

    def det(P, mask, score):
        return {"part": "holed_block", "T_cam_obj": P.tolist(), "score": score, "region_pixels": encode_mask(mask)}

    def outcomes(*dets, rejected=(), regions=(masks[0], masks[1])):
        doc = {"camera": "cam0", "detections": list(dets),
               "rejections": [{"region": 9, "reason": "-", "kind": kind, "region_pixels": encode_mask(m)}
                              for m, kind in rejected]}
        if regions is not None:
            doc["region_map"] = encode_mask(np.any(regions, axis=0))
        scores = score_scene(scene, doc, {"holed_block": part})
        return scores["parts"]["holed_block"]["visible>=0.1"]["outcomes"]

    def only(**counts):
        return {o: counts.get(o, 0) for o in ("found", "wrong_pose", "not_read", "outside_regions", "not_tried")}

    found = det(T[0], masks[0], 0.9)
    assert outcomes(found, det(turned, masks[1], 0.5)) == only(found=1, wrong_pose=1)
    assert outcomes(found, det(T[1], masks[1], 0.5)) == only(found=2)
    for kind in ("unread", "merged"):  # read, and refused
        assert outcomes(found, rejected=[(masks[1], kind)]) == only(found=1, not_read=1)
    for kind in ("small", "explained"):  # never read
        assert outcomes(found, rejected=[(masks[1], kind)]) == only(found=1, not_tried=1)
    assert outcomes(found, regions=(masks[0],)) == only(found=1, outside_regions=1)
    assert outcomes(found) == only(found=1, not_tried=1)
    # the first that holds: a wrong pose before a refusal, a refusal before the region map
    assert outcomes(found, det(turned, masks[1], 0.5), rejected=[(masks[1], "unread")]) == only(found=1, wrong_pose=1)
    assert outcomes(found, rejected=[(masks[1], "unread")], regions=(masks[0],)) == only(found=1, not_read=1)
    # a poses file from before the region map was kept: its refused regions have no pixels either
    old = {"camera": "cam0", "detections": [found], "rejections": [{"region": 9, "reason": "-"}]}
    assert score_scene(scene, old, {"holed_block": part})["parts"]["holed_block"]["visible>=0.1"]["outcomes"] == dict(
        only(found=1, not_tried=1), not_read=None, outside_regions=None)
    # at the share of its visible pixels in the regions it is inside them, under it outside
    ys, xs = np.nonzero(masks[1])
    k = len(ys) // 3
    monkeypatch.setattr(sim.score, "OUTSIDE_SHARE", k / len(ys))
    for n, expected in ((k, "not_tried"), (k - 1, "outside_regions")):
        some = np.zeros_like(masks[1])
        some[ys[:n], xs[:n]] = True
        assert outcomes(found, regions=(masks[0], some))[expected] == 1, (n, expected)
    monkeypatch.undo()
    # pooled over scenes, a count one scene could not tell is unknown in the sum
    seen = score_scene(scene, {"camera": "cam0", "detections": [found], "region_map": encode_mask(masks[0])},
                       {"holed_block": part})
    assert pool_scores([seen, seen], "holed_block", min_visible=0.1)["outcomes"] == only(found=2, outside_regions=2)
    unknown = score_scene(scene, old, {"holed_block": part})
    assert pool_scores([seen, unknown], "holed_block", min_visible=0.1)["outcomes"] == dict(
        only(found=2, not_tried=1), not_read=None, outside_regions=None)
    # a region map that is not runs within the image: one line naming it
    with pytest.raises(InputError, match="region_map: not runs"):
        score_scene(scene, {"camera": "cam0", "detections": [found], "region_map": [[10 ** 9, 5]]},
                    {"holed_block": part})


def test_the_attitude_a_pose_shows_is_the_group_of_its_nearest_dome_direction(tree):
    from scenes.errors import InputError as Refused
    from tree.dome import dodecahedral_dome, viewer_frame

    dome = dodecahedral_dome().centres
    group_of = {m: g["index"] for g in tree.groups for m in g["members"]}
    t = np.array([0.02, -0.01, 0.45])  # off the optical axis: the viewer direction is the line of sight's
    aim = _turn_onto(t / np.linalg.norm(t), np.array([0.0, 0.0, 1.0]))
    for k, d in enumerate(dome):
        # seen from dome direction k, nudged 5 deg towards its nearest neighbour (half a cell is about 10 deg)
        near = dome[np.argsort(dome @ d)[-2]]
        side = (near - (near @ d) * d) / np.linalg.norm(near - (near @ d) * d)
        R = aim @ viewer_frame(d + np.tan(np.radians(5.0)) * side)
        assert tree.groups_seen(R, t) == {group_of[k]}, k
    # a symmetry that turns direction 7 onto direction 0 adds direction 7's group to direction 0's
    assert group_of[0] != group_of[7]
    R = aim @ viewer_frame(dome[0])
    assert tree.groups_seen(R, t, [np.eye(3), _turn_onto(dome[0], dome[7])]) == {group_of[0], group_of[7]}
    # twins are one attitude; a group with no class (nothing detectable) is its own; another index is refused
    for g in tree.groups:
        key = tree.attitude_key(g["index"])
        assert key == (("class", g["class"]) if g.get("class") is not None else ("group", g["index"]))
    with pytest.raises(Refused, match="not a shape group"):
        tree.attitude_key(len(tree.groups) + 3)


def _turn_onto(a, b):
    """The least rotation taking unit vector ``b`` onto unit vector ``a``."""
    v, c = np.cross(b, a), float(b @ a)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)
