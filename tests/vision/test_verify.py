"""The verification's pieces with known answers: the predicted depth map and edges of a box,
the edge shift that puts a slid box back, the first stage's check from one prediction, the fit
followed by the edge shift, the same answers from one worker and from two, and the
near-repeat filter of the hypotheses."""

import json
import multiprocessing
import os
import signal
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
import trimesh

from scenes.errors import InputError
from scenes.part import surface_samples
from scenes.transforms import axis_angle_matrix, make_transform
from sim.rig import intrinsics
from vision.depth_check import BATCH as BATCH_SIZE, DepthCheck, _median
from vision.recognize import confidence
from vision.verify import DISTINCT, _distinct_poses, runner_up
from vision.workers import Workers

W, H = 320, 240
K = intrinsics(W, H, 40.0)
BOX = (0.040, 0.030, 0.020)


def _seen(T, box=BOX):
    """The depth map of the box at ``T`` alone (its predicted one, every sample) and its outline."""
    pix, z, _ = _check(box=box).predict(T)
    depth = np.full(H * W, np.nan)
    depth[pix] = z
    return depth.reshape(H, W), _outline(T, box)


def _seen_box():
    """The box at its pose, the check of a sensor that saw it alone, and its region's pixels,
    full and halved."""
    truth = _box_pose()
    depth, edges = _seen(truth)
    check = _check(edges=edges, depth=depth)
    region = np.flatnonzero(np.isfinite(depth.ravel()))
    return truth, check, region, check.half_pixels(region)


def _check(edges=None, depth=None, box=BOX):
    mesh = trimesh.creation.box(extents=box)
    points, normals = surface_samples(mesh, 40000, seed=1)
    model = SimpleNamespace(dense_points=points, dense_normals=normals)
    maps = SimpleNamespace(depth=np.full((H, W), np.nan) if depth is None else depth,
                           needles=[SimpleNamespace(normals=np.zeros((H, W, 3)), solved=np.zeros((H, W), bool))],
                           edges=None if edges is None else SimpleNamespace(edges=edges))
    return DepthCheck(model, maps, SimpleNamespace(K=K))


def _box_pose(dx=0.0, dy=0.0, turn=0.3, box=BOX):
    # the box turned ``turn`` rad about the view, its top face 0.4 m from the camera, facing it
    R = axis_angle_matrix(np.array([0.0, 0.0, 1.0]), turn) @ axis_angle_matrix(np.array([1.0, 0.0, 0.0]), np.pi)
    return make_transform(R, [dx, dy, 0.4 + box[2] / 2])


def _outline(T, box=BOX):
    """The box's image edges drawn independently: the outline of the hull of its projected
    corners and of its near face (head-on, the side faces are slivers)."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * np.array(box) / 2
    q = corners @ T[:3, :3].T + T[:3, 3]
    uv = q @ K.T
    uv = uv[:, :2] / uv[:, 2:]
    img = np.zeros((H, W), np.uint8)
    hull = cv2.convexHull(np.round(uv).astype(np.int32))
    cv2.polylines(img, [hull], True, 1, 1)
    near = q[:, 2] < T[2, 3]
    face = cv2.convexHull(np.round(uv[near]).astype(np.int32))
    cv2.polylines(img, [face], True, 1, 1)
    return img.astype(bool)


def test_the_predicted_depth_map_is_the_near_face_of_the_box():
    check = _check()
    T = _box_pose()
    pix, z, n = check.predict(T)
    assert np.all(np.diff(pix) > 0)  # one sample per pixel, in pixel order
    near = np.abs(z - 0.4) < 1e-9 + 1e-6
    assert near.mean() > 0.95  # head-on, the near face fills nearly all of it
    assert np.allclose(n[near], [0.0, 0.0, -1.0], atol=1e-9)
    # its pixels cover the near face's projected area (the samples leave some gaps)
    area = BOX[0] * BOX[1] * (K[0, 0] / 0.4) ** 2
    assert 0.6 * area < near.sum() < 1.05 * area


@pytest.mark.parametrize("turn", [0.0, 0.3])
def test_the_predicted_edges_lie_on_the_box_outline(turn):
    T = _box_pose(turn=turn)
    truth = _outline(T)
    check = _check(edges=truth)
    top, left, e, depth = check.predicted_edges(T)
    assert depth == pytest.approx(0.4, abs=0.002)  # the near face's outline and creases
    rows, cols = np.nonzero(e)
    # back to full-resolution pixel centres
    u, v = 2 * (cols + left) + 0.5, 2 * (rows + top) + 0.5
    far = cv2.distanceTransform((~truth).astype(np.uint8), cv2.DIST_L2, 3)
    d = far[np.clip(np.round(v).astype(int), 0, H - 1), np.clip(np.round(u).astype(int), 0, W - 1)]
    assert len(u) > 50 and np.mean(d <= 2.5) > 0.9
    # a halved pixel spans two: none lies more than one halved pixel outside the outline
    assert np.mean(d <= 1.5) > 0.7
    # ... and the support of the true pose is nearly all of them
    assert check.edge_shift(T, reach_px=0)[1] > 0.9


@pytest.mark.parametrize("turn, box", [(0.3, BOX), (0.0, BOX), (0.3, (0.040, 0.030, 0.100))])
def test_the_edge_shift_puts_a_slid_box_back(turn, box):
    truth = _box_pose(turn=turn, box=box)
    check = _check(edges=_outline(truth, box), box=box)
    slid = _box_pose(0.015, -0.010, turn=turn, box=box)  # 15 mm right, 10 mm up: 16 and 11 pixels
    assert np.linalg.norm(check.edge_shift(slid, reach_px=8)[0][:3, 3] - truth[:3, 3]) > 0.008  # out of reach
    moved, support = check.edge_shift(slid, reach_px=40)
    # within half a halved pixel on each axis (0.91 mm at 0.4 m), also for the tall box, whose
    # origin lies 5 cm behind the face whose edges are matched (scaled by the origin's depth,
    # the shift would be 1.6 mm too long)
    half = 0.5 * 0.4 / (K[0, 0] / 2)
    assert np.all(np.abs(moved[:2, 3] - truth[:2, 3]) <= half + 1e-4) and moved[2, 3] == truth[2, 3]
    assert np.allclose(moved[:3, :3], slid[:3, :3])  # a shift only
    assert support > 0.9
    assert check.edge_shift(slid, reach_px=0)[1] < 0.5  # where it was, its edges missed


def test_without_an_edge_map_the_pose_stays_and_the_depth_check_decides():
    slid = _box_pose(0.015, -0.010)
    same, support = _check().edge_shift(slid)
    assert np.array_equal(same, slid) and support == 1.0


def test_the_edges_hidden_behind_a_nearer_surface_are_not_predicted():
    T = _box_pose()
    depth = np.full((H, W), np.nan)
    depth[:, : W // 2] = 0.3  # something 10 cm nearer covers the left half
    top, left, e, _ = _check(edges=_outline(T), depth=depth).predicted_edges(T)
    cols = np.nonzero(e)[1] + left
    assert len(cols) and np.all(2 * cols + 1 >= W // 2 - 2)


def test_near_repeats_of_a_pose_are_left_out():
    a = make_transform(np.eye(3), [0.0, 0.0, 0.4])
    b = make_transform(axis_angle_matrix(np.array([0.0, 1.0, 0.0]), np.radians(2.0)), [0.001, 0.0, 0.4])
    c = make_transform(axis_angle_matrix(np.array([0.0, 1.0, 0.0]), np.radians(5.0)), [0.0, 0.0, 0.4])
    d = make_transform(np.eye(3), [0.0, 0.005, 0.4])
    assert _distinct_poses([a, b, c, d, a]) == [0, 2, 3]


def test_the_runner_up_is_the_best_answer_that_puts_the_part_elsewhere():
    # a 0.10 x 0.04 x 0.02 m box with a half turn about z among its symmetries; span 0.11 m
    box = trimesh.creation.box(extents=(0.10, 0.04, 0.02))
    z = np.array([0.0, 0.0, 1.0])
    model = SimpleNamespace(part=SimpleNamespace(mesh=box), span=float(np.linalg.norm(box.extents)),
                            symmetries=np.stack([np.eye(3), axis_angle_matrix(z, np.pi)]))
    T = make_transform(np.eye(3), [0.0, 0.0, 0.5])
    elsewhere = DISTINCT * model.span

    def moved(dx, turn=0.0):
        return make_transform(axis_angle_matrix(z, turn), [dx, 0.0, 0.5])

    answers = [(T, 0.5), (moved(0.0, np.pi), 0.49), (moved(0.5 * elsewhere), 0.48), (moved(1.01 * elsewhere), 0.3),
               (moved(0.0, np.pi / 2), 0.2)]
    # the half turn is the same place (a symmetry), half the reach is the same reading: 0.3 is next
    assert runner_up(model, T, answers) == 0.3
    assert runner_up(model, T, answers[:3]) == 0.0  # nothing elsewhere
    # a quarter turn moves the box's corners by up to 0.076 m: elsewhere
    assert runner_up(model, T, [answers[0], answers[-1]]) == 0.2


def test_the_confidence_is_the_score_less_half_its_runner_up():
    assert confidence(0.4, 0.0) == 0.4  # no other reading
    assert confidence(0.4, 0.1) == pytest.approx(0.35)
    assert confidence(0.4, 0.4) == pytest.approx(0.2)  # two readings explain it equally
    assert confidence(0.4, 0.5) == pytest.approx(0.2)  # never below half the score


def test_poses_a_symmetry_turns_into_each_other_are_repeats():
    z = np.array([0.0, 0.0, 1.0])
    half_turn = axis_angle_matrix(z, np.pi)[None]
    turns = [make_transform(axis_angle_matrix(z, np.radians(a)), [0.0, 0.0, 0.4]) for a in range(0, 360, 15)]
    # a half turn about z: the turns 180 deg apart are one (12 of 24 left)
    assert _distinct_poses(turns, symmetries=np.concatenate([np.eye(3)[None], half_turn])) == list(range(12))
    # about a continuous axis (every 5 deg): all are one; about x, none is another
    axis = np.stack([axis_angle_matrix(z, np.radians(a)) for a in range(0, 360, 5)])
    assert _distinct_poses(turns, symmetries=axis) == [0]
    assert _distinct_poses(turns, symmetries=[np.eye(3), axis_angle_matrix(np.array([1.0, 0.0, 0.0]), np.pi)]) \
        == list(range(24))
    # the same turn elsewhere stays
    moved = make_transform(turns[12][:3, :3], [0.01, 0.0, 0.4])
    assert _distinct_poses([turns[0], moved], symmetries=np.concatenate([np.eye(3)[None], half_turn])) == [0, 1]


def test_the_first_stage_puts_a_slid_box_back_and_checks_it_from_one_prediction():
    truth, check, region, region_half = _seen_box()
    v, u = np.divmod(region, W)
    assert np.array_equal(region_half, np.unique((v // 2) * (W // 2) + u // 2))
    slid = _box_pose(0.012, -0.008)  # 13 and 9 pixels: within the first stage's reach
    moved, support, score = check.placed(slid, region_half)
    halved = 0.4 / (K[0, 0] / 2)  # the shift is found in whole halved pixels (1.8 mm at 0.4 m)
    assert np.all(np.abs(moved[:2, 3] - truth[:2, 3]) <= halved) and support > 0.9
    at_truth = check.placed(truth, region_half)
    assert score == pytest.approx(at_truth[2], abs=0.1) and score > 0.8  # nearly every pixel agrees
    assert check.placed(_box_pose(0.012, -0.008, turn=1.2), region_half)[2] < 0.8 * score  # a wrong turn


def test_poses_checked_together_get_the_answers_each_gets_alone():
    # placed_many lays the poses' predictions side by side as tiles of one image: a tile must see
    # nothing of its neighbours (edges, gaps, creases, hidden edges), whatever the batch holds
    truth, check, region, region_half = _seen_box()
    poses = [_box_pose(dx, dy, turn) for dx in (-0.02, -0.005, 0.015) for dy in (-0.01, 0.0, 0.008)
             for turn in (0.3, 1.0, 2.2, 2.9)]
    poses.insert(5, make_transform(np.eye(3), [0.0, 0.0, -0.5]))  # behind the camera: nothing predicted
    poses.insert(9, _box_pose(0.2, 0.0))  # half out of the image
    poses += [truth, _box_pose(0.0, 0.0, turn=0.3 + np.pi)]  # the truth and its half turn, side by side
    together = check.placed_many(poses, region_half)
    assert len(together) == len(poses) > BATCH_SIZE  # more than one batch
    for T, (moved, support, score) in zip(poses, together):
        alone = check.placed(T, region_half)
        assert np.array_equal(moved, alone[0]) and (support, score) == alone[1:]
    assert together[5][1:] == (0.0, 0.0) and together[-2][2] > 0.8
    # and the predictions themselves
    for T, (pix, z, n) in zip(poses, check._predict_block(np.array(poses), coarse=True, half=True)):
        one = check.predict(T, coarse=True, half=True)
        assert np.array_equal(pix, one[0]) and np.array_equal(z, one[1]) and np.array_equal(n, one[2])


def _reference():
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "data" / "derive_first_stage_reference.py"
    spec = importlib.util.spec_from_file_location("derive_first_stage_reference", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, json.loads(path.with_name("first_stage_reference.json").read_text())


@pytest.mark.parametrize("edges", ["edges", "no_edges"])
def test_the_batched_first_stage_gives_what_one_pose_at_a_time_gave(edges, monkeypatch):
    # known answers from the code before the batches (tests/data/derive_first_stage_reference.py):
    # a ray-cast box with depth holes and a band without needles; poses behind the camera, too
    # far to fill 20 pixels, half out of the image, near it; with and without an edge map
    import vision.depth_check as dc

    module, ref = _reference()
    model, maps, camera, region = module.scene()
    if edges == "no_edges":
        maps = SimpleNamespace(**{**vars(maps), "edges": None})
    check = DepthCheck(model, maps, camera)
    half = check.half_pixels(region)
    poses = [np.array(T) for T in ref["poses"]]

    def agree(got):
        for (moved, support, score), want in zip(got, ref[edges]):
            assert np.allclose(moved, want["moved"], atol=1e-12)
            assert support == pytest.approx(want["support"], abs=1e-12)
            assert score == pytest.approx(want["score"], abs=1e-12)

    agree(check.placed_many(poses, half))
    if edges == "edges":  # the truth, and the poses slid and found back
        assert sum(r["score"] > 0.5 for r in ref[edges]) >= 5
    monkeypatch.setattr(dc, "EDGE_CANVAS_PX", 5000)  # every batch's edges in parts, down to one tile
    agree(check.placed_many(poses, half))
    assert check.placed_many([], half) == []


def test_the_median_by_partition_is_numpys():
    rng = np.random.default_rng(5)
    for m in (1, 2, 3, 10, 11, 400, 401):
        x = rng.normal(size=m)
        assert _median(x) == float(np.median(x))


def test_a_fit_pulled_sideways_is_put_back_by_the_edges():
    truth = _box_pose()
    depth, edges = _seen(truth)
    check = _check(edges=edges, depth=depth + 0.002)  # the stereo 2 mm behind the part
    region = np.flatnonzero(np.isfinite(depth.ravel()))
    start = _box_pose(0.004, 0.003)  # 4 and 3 mm off: the depth alone cannot see a face slide
    start[2, 3] += 0.003
    fitted, v = check.fit_and_check(start, region, coarse=False)
    half = 0.5 * 0.4 / (K[0, 0] / 2)
    assert np.all(np.abs(fitted[:2, 3] - truth[:2, 3]) <= half + 1e-4)
    assert fitted[2, 3] == pytest.approx(truth[2, 3] + 0.002, abs=5e-4)  # onto the measured depth
    assert v["score"] == pytest.approx(v["depth_score"] * v["edge_support"]) and v["edge_support"] > 0.9
    # a pose given as ``also`` that checks better is taken: from 30 mm off neither the fit nor
    # the edges' 8 pixels reach it
    far = _box_pose(0.030, 0.0)
    got, w = check.fit_and_check(far, region, coarse=False, also=(truth,))
    assert np.array_equal(got, truth) and w["score"] > 0.5


def test_one_worker_and_two_give_the_same_answers():
    truth, check, region, region_half = _seen_box()
    poses = [_box_pose(dx, dy, turn) for dx in (-0.01, 0.0, 0.01) for dy in (-0.005, 0.005) for turn in (0.2, 0.3)]
    jobs = [(T, region, coarse, None, ()) for T in poses[:4] for coarse in (True, False)]
    with Workers(check, 1) as one, Workers(check, 2) as two:
        assert two.pool is not None or "fork" not in multiprocessing.get_all_start_methods()
        for a, b in zip(one.placed(poses, region_half), two.placed(poses, region_half)):
            assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]
        for (Ta, va), (Tb, vb) in zip(one.fitted(jobs), two.fitted(jobs)):
            assert np.array_equal(Ta, Tb) and va["score"] == vb["score"]
        two.close()
        two.close()  # again: nothing
    for bad in (0, -1, 1.5, "two", True):
        with pytest.raises(InputError, match="workers"):
            Workers(check, bad)


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="the pool forks")
def test_a_worker_that_dies_fails_the_call_and_does_not_hang_it():
    truth, check, _, region_half = _seen_box()
    with Workers(check, 2) as two:
        pid, process = next(iter(two.pool._processes.items()))
        os.kill(pid, signal.SIGKILL)  # killed, as for memory
        process.join(10)
        time.sleep(0.5)  # the pool notices
        with pytest.raises(BrokenProcessPool):
            two.placed([truth] * 8, region_half)


def test_a_fragment_of_a_face_is_slid_to_either_end_of_it():
    from vision.verify import _slides, _slides_of_turns

    mesh = trimesh.creation.box(extents=(0.060, 0.020, 0.010))
    points, normals = surface_samples(mesh, 40000, seed=1)
    model = SimpleNamespace(dense_points=points, dense_normals=normals)
    R = axis_angle_matrix(np.array([0.0, 0.0, 1.0]), 0.3)
    t = np.array([0.01, -0.02, 0.4])
    rng = np.random.default_rng(3)

    def seen(x0, x1):  # a piece of the top face, x in [x0, x1], in the camera frame
        p = np.column_stack([rng.uniform(x0, x1, 2000), rng.uniform(-0.01, 0.01, 2000), np.full(2000, 0.005)])
        return p @ R.T + t

    def top(x):  # the top face's work region, its centre (what the attitude saw of the face) at x
        return SimpleNamespace(normal=np.array([0.0, 0.0, 1.0]), centre=np.array([x, 0.0, 0.005]), curved=False)

    # the right third seen, x in [10, 30] mm: its centre may lie 20 mm either side of the face's
    for centre, ends in ((0.0, [-0.020, 0.020]), (0.010, [-0.030, 0.010])):
        offsets = _slides(model, top(centre), R, seen(0.010, 0.030))
        assert len(offsets) == 2
        assert np.allclose(sorted(float(o[0]) for o in offsets), ends, atol=0.001)
        assert all(abs(o[1]) < 1e-3 and abs(o[2]) < 1e-9 for o in offsets)  # along the face's major axis
        # the slide puts the region's centre (on the work region's centre at the unslid pose) on the
        # object point it shows: one of the two ends is the truth, x = 20 mm
        assert min(np.linalg.norm(top(centre).centre + o - [0.020, 0.0, 0.005]) for o in offsets) < 0.001
    # every turn at once gives what each gives alone
    turns = np.stack([axis_angle_matrix(np.array([0.0, 0.0, 1.0]), a) for a in (0.3, 1.1, 2.0)])
    fragment = seen(0.010, 0.030)
    for offsets, one in zip(_slides_of_turns(model, top(0.010), turns, fragment), turns):
        alone = _slides(model, top(0.010), one, fragment)
        assert len(offsets) == len(alone) and all(np.allclose(a, b, atol=1e-12) for a, b in zip(offsets, alone))
    # the whole face seen fills it: nothing to slide; a curved region is never slid
    assert _slides(model, top(0.0), R, seen(-0.030, 0.030)) == []
    assert _slides(model, SimpleNamespace(**{**vars(top(0.0)), "curved": True}), R, seen(0.010, 0.030)) == []


def test_a_sweep_hypothesis_slid_along_the_face_shows_the_fragment_where_it_is():
    from vision.interpretation import Interpretation, pose
    from vision.verify import _slides, slid

    mesh = trimesh.creation.box(extents=(0.060, 0.020, 0.010))
    points, normals = surface_samples(mesh, 40000, seed=1)
    model = SimpleNamespace(dense_points=points, dense_normals=normals)
    R = axis_angle_matrix(np.array([0.0, 0.0, 1.0]), 0.3)
    truth = make_transform(R, [0.01, -0.02, 0.4])
    fragment = np.column_stack([np.linspace(0.010, 0.030, 50).repeat(20), np.tile(np.linspace(-0.010, 0.010, 20), 50),
                                np.full(1000, 0.005)])  # object frame: the right third of the top face, to its end
    seen = fragment @ R.T + truth[:3, 3]
    # the work region off the face's centre (the attitude saw part of the face), so that the two slides
    # differ from their mirror images: a slide the wrong way misses
    region = SimpleNamespace(normal=np.array([0.0, 0.0, 1.0]), centre=np.array([0.010, 0.0, 0.005]), curved=False)
    T = pose(Interpretation(region, R, 0.0, "sweep"), SimpleNamespace(centre=seen.mean(axis=0)))
    assert np.linalg.norm(T[:3, 3] - truth[:3, 3]) > 0.008  # the unslid pose puts the work region on the fragment
    moved = [slid(T, o) for o in _slides(model, region, R, seen)]  # as vision.verify.hypotheses slides it
    assert min(np.linalg.norm(S[:3, 3] - truth[:3, 3]) for S in moved) < 0.001
    assert all(np.allclose(S[:3, :3], R) for S in moved)
