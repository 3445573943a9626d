"""BOP's pose errors and matching with known answers: zero for the truth and every symmetric
equivalent of it, the textbook values for known perturbations."""

import numpy as np
import pytest

from scenes.errors import InputError
from scenes.transforms import axis_angle_matrix
from sim.metrics import add, adds, average_recall, match, mspd, mssd, recall, visibility, vsd

K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])
BOX = np.array([[x, y, z] for x in (-0.03, 0.03) for y in (-0.02, 0.02) for z in (-0.01, 0.01)])  # 60x40x20 mm
R0 = axis_angle_matrix(np.array([1.0, 2.0, 3.0]) / np.sqrt(14), 0.7)
T0 = np.array([0.01, -0.02, 0.8])
C2Z = axis_angle_matrix(np.array([0.0, 0.0, 1.0]), np.pi)  # the box's half turns are symmetries
SYM = [np.eye(3), C2Z]


def test_the_truth_and_its_symmetric_equivalents_have_zero_error():
    for S in SYM:
        R = R0 @ S
        assert mssd(R, T0, R0, T0, BOX, SYM) == pytest.approx(0.0, abs=1e-12)
        assert mspd(R, T0, R0, T0, K, BOX, SYM) == pytest.approx(0.0, abs=1e-9)
        assert add(R, T0, R0, T0, BOX, SYM) == pytest.approx(0.0, abs=1e-12)
        assert adds(R, T0, R0, T0, BOX) == pytest.approx(0.0, abs=1e-12)
    # without the symmetry, the half turn is an error: the box's corners move by their diagonal in xy
    assert mssd(R0 @ C2Z, T0, R0, T0, BOX) == pytest.approx(2 * np.hypot(0.03, 0.02))


def test_known_perturbations_give_the_textbook_values():
    shift = np.array([0.003, 0.0, 0.004])  # 5 mm
    assert mssd(R0, T0 + shift, R0, T0, BOX, SYM) == pytest.approx(0.005)
    assert add(R0, T0 + shift, R0, T0, BOX, SYM) == pytest.approx(0.005)
    assert adds(R0, T0 + shift, R0, T0, BOX) <= 0.005 + 1e-12
    # ADD-S averages over the truth's points, each to the estimate's nearest (bop_toolkit's adi)
    line = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.02, 0.0, 0.0], [0.1, 0.0, 0.0]])
    far = np.array([0.0, 0.0, 0.0])
    est = np.array([0.05, 0.0, 0.0])  # the estimate shifted 50 mm along the line
    # truth points 0, 10, 20, 100 mm; estimate's 50, 60, 70, 150 mm: nearest 50, 40, 30, 30 -> mean 37.5 mm
    assert adds(np.eye(3), est, np.eye(3), far, line) == pytest.approx(0.0375)
    # a sideways shift at the depth of the points: f * dx / z pixels for every point
    flat = np.array([[0.0, 0.0, 0.0], [0.01, 0.01, 0.0], [-0.02, 0.01, 0.0]])
    assert mspd(np.eye(3), [0.002, 0, 1.0], np.eye(3), [0, 0, 1.0], K, flat) == pytest.approx(1.2)
    # a turn by theta about z: a point at radius r moves 2 r sin(theta / 2); the farthest corner counts
    theta = np.radians(10.0)
    Rz = axis_angle_matrix(np.array([0.0, 0.0, 1.0]), theta)
    r = np.hypot(0.03, 0.02)
    assert mssd(R0 @ Rz, T0, R0, T0, BOX, SYM) == pytest.approx(2 * r * np.sin(theta / 2))
    assert add(R0 @ Rz, T0, R0, T0, BOX, SYM) == pytest.approx(2 * r * np.sin(theta / 2))  # all corners at r


def test_vsd_counts_the_pixels_that_disagree():
    test = np.full((4, 4), 1.0)
    gt = np.zeros((4, 4))
    gt[:2] = 1.0  # the part is the top half, seen
    assert np.allclose(vsd(gt, gt, test, [0.01, 0.05]), 0.0)
    far = np.where(gt > 0, 1.03, 0.0)  # 30 mm too far where the truth is seen: wrong under tau 30 mm
    assert np.allclose(vsd(far, gt, test, [0.01, 0.05]), [1.0, 0.0])
    hidden = np.zeros((4, 4))
    hidden[2:] = 1.05  # the lower half, 50 mm behind the test surface: not visible, so only the truth counts
    assert np.allclose(vsd(hidden, gt, test, [0.01]), [1.0])
    near = np.where(gt > 0, 1.01, 0.0)  # 10 mm off, still visible: wrong at tau 5 mm, right at 20 mm
    assert np.allclose(vsd(near, gt, test, [0.005, 0.02]), [1.0, 0.0])
    half = np.zeros((4, 4))
    half[:1] = 1.0  # covers half the truth's pixels
    assert np.allclose(vsd(half, gt, test, [0.01]), [0.5])
    assert np.allclose(vsd(np.zeros((4, 4)), np.zeros((4, 4)), test, [0.01]), [1.0])  # nothing seen
    assert visibility(np.zeros((4, 4)), gt).sum() == 8  # unknown test depth: visible
    with pytest.raises(InputError, match="dist_model: shape"):
        visibility(test, np.zeros((3, 3)))


def test_matching_is_greedy_by_score_one_estimate_per_ground_truth():
    errors = np.array([[0.01, 0.5], [0.02, 0.03], [0.04, 0.2]])  # 3 estimates x 2 truths
    scores = np.array([0.9, 0.8, 0.95])
    # estimate 2 (best score) takes truth 0; estimate 0 then finds only truth 1, too far; estimate 1 takes truth 1
    assert match(errors, scores, 0.05).tolist() == [-1, 1, 0]
    assert match(errors, scores, 0.015).tolist() == [0, -1, -1]
    # recall keeps the best-scored estimates, as many as the targets (BOP19's n_top): estimates 2 and 0
    assert recall(errors, scores, 0.05, [0, 1]) == 0.5 and recall(errors, scores, 0.015, [0, 1]) == 0.5
    assert average_recall(errors, scores, [0.015, 0.05], [0, 1]) == 0.5
    assert np.isnan(recall(errors, scores, 0.05, []))
    with pytest.raises(InputError, match="one row per estimate"):
        match(errors, scores[:2], 0.05)


def test_recall_matches_targets_only_and_the_best_scored_estimates_only():
    # BOP's rules, each with a case where ignoring it changes the answer
    nontarget = np.array([[0.04, 0.01]])  # truth 1 is not a target (under 10% visible): it cannot take the estimate
    assert recall(nontarget, [0.9], 0.05, [0]) == 1.0
    ntop = np.array([[0.5], [0.01]])  # one target: only the best-scored estimate counts, and it is wrong
    assert recall(ntop, [0.9, 0.2], 0.05, [0]) == 0.0
    assert recall(ntop, [0.2, 0.9], 0.05, [0]) == 1.0
    with pytest.raises(InputError, match="scores: not all finite"):
        recall(ntop, [np.nan, 0.9], 0.05, [0])


def test_bad_poses_are_refused_in_one_line():
    with pytest.raises(InputError, match="R_est, t_est"):
        mssd(np.eye(3), [np.nan, 0, 0], R0, T0, BOX)
    with pytest.raises(InputError, match="vertices"):
        mssd(np.eye(3), T0, R0, T0, np.zeros((0, 3)))


def test_a_turn_about_a_continuous_axis_scores_as_bop_samples_it():
    from scenes.library import load_part
    from sim.score import scoring_rotations

    part = load_part("flanged_cylinder")
    (axis,) = part.symmetry.continuous
    d = part.diameter
    v = np.asarray(part.mesh.vertices)
    turned = R0 @ axis_angle_matrix(np.asarray(axis), np.radians(37.3))  # right up to the symmetry
    # BOP's sampling (315 turns) leaves under 0.005 of the diameter; every 10 deg would leave far more
    assert mssd(turned, T0, R0, T0, v, scoring_rotations(part)) < 0.005 * d
    assert mssd(turned, T0, R0, T0, v, part.symmetry.rotations(continuous_step_deg=10.0)) > 0.02 * d
