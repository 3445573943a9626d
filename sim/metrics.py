"""Pose errors and recall, as the BOP benchmark defines them (Hodan et al., "BOP Challenge
2020 on 6D Object Localization", and ``bop_toolkit_lib/pose_error.py``), symmetry-aware.

Every pose is ``(R, t)``: object frame to camera frame, metres. ``symmetries`` is a sequence
of ``(3, 3)`` rotations about the object origin (the centre of mass) that map the part onto
itself, identity included (:meth:`scenes.symmetry.Symmetry.rotations`); a pose ``(R S, t)`` is
then as right as ``(R, t)``.

- :func:`mssd`: maximum symmetry-aware surface distance (metres), over the model's vertices.
- :func:`mspd`: maximum symmetry-aware projection distance (pixels).
- :func:`vsd`: visible surface discrepancy, from distance images of the estimate, the truth
  and the test image (symmetric by construction: it compares what is seen).
- :func:`add`: average distance of model points, the smallest over the symmetries; :func:`adds`:
  average distance to the closest model point (ADD-S).
- :func:`match` and :func:`recall`: BOP's matching (estimates by descending score, each to the
  unmatched ground truth with the smallest error under the threshold; only the targets can
  be matched, and only as many best-scored estimates as there are targets take part) and the
  recall at a threshold; :func:`average_recall`: mean recall over BOP's thresholds
  (``THRESHOLDS``, ``MSPD_THRESHOLDS_PX``).
"""

import numpy as np
from scipy.spatial import cKDTree

from scenes.errors import InputError

THRESHOLDS = tuple(np.round(np.arange(0.05, 0.51, 0.05), 2))  # of the diameter (MSSD, VSD's tau and theta)
MSPD_THRESHOLDS_PX = tuple(float(x) for x in np.arange(5, 51, 5))  # times the image width / 640
VSD_DELTA = 0.015  # metres: BOP's misalignment tolerance for the visibility masks
ADD_THRESHOLD = 0.1  # of the diameter: the customary ADD(-S) threshold


def _pose(R, t, where):
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    if R.shape != (3, 3) or t.shape != (3,) or not (np.isfinite(R).all() and np.isfinite(t).all()):
        raise InputError(f"{where}: R {R.shape}, t {t.shape}; expected a finite (3, 3) rotation and (3,) translation")
    return R, t


def _points(points, where="points"):
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or not len(p) or not np.isfinite(p).all():
        raise InputError(f"{where}: shape {p.shape}; expected finite (N, 3) model points, metres, N >= 1")
    return p


def _symmetries(symmetries):
    S = np.asarray(symmetries if symmetries is not None else [np.eye(3)], dtype=np.float64).reshape(-1, 3, 3)
    if not len(S):
        raise InputError("symmetries: none; expected at least the identity")
    return S


def _under_symmetries(R_gt, t_gt, points, symmetries):
    """``(S, N, 3)``: ``points`` under the truth turned by each symmetry, ``R_gt S x + t_gt``."""
    RS = np.einsum("ij,njk->nik", R_gt, _symmetries(symmetries))
    return np.einsum("vk,nik->nvi", points, RS) + t_gt


def mssd(R_est, t_est, R_gt, t_gt, vertices, symmetries=None):
    """``float`` metres: ``min_S max_x || (R_est x + t_est) - (R_gt S x + t_gt) ||`` over the
    model's ``vertices`` (the maximum over a mesh is at a vertex)."""
    (Re, te), (Rg, tg) = _pose(R_est, t_est, "R_est, t_est"), _pose(R_gt, t_gt, "R_gt, t_gt")
    v = _points(vertices, "vertices")
    d = np.linalg.norm(v @ Re.T + te - _under_symmetries(Rg, tg, v, symmetries), axis=2)
    return float(d.max(axis=1).min())


def project(points_cam, K):
    """``(..., 2)`` pixels of camera-frame points (OpenCV pinhole)."""
    p = np.asarray(points_cam, dtype=np.float64)
    uvw = p @ np.asarray(K, dtype=np.float64).T
    with np.errstate(divide="ignore", invalid="ignore"):
        return uvw[..., :2] / uvw[..., 2:3]


def mspd(R_est, t_est, R_gt, t_gt, K, vertices, symmetries=None):
    """``float`` pixels: ``min_S max_x || proj(R_est x + t_est) - proj(R_gt S x + t_gt) ||``."""
    (Re, te), (Rg, tg) = _pose(R_est, t_est, "R_est, t_est"), _pose(R_gt, t_gt, "R_gt, t_gt")
    v = _points(vertices, "vertices")
    d = np.linalg.norm(project(v @ Re.T + te, K) - project(_under_symmetries(Rg, tg, v, symmetries), K), axis=2)
    return float(d.max(axis=1).min())


def add(R_est, t_est, R_gt, t_gt, points, symmetries=None):
    """``float`` metres: the mean distance between the model ``points`` under the two poses,
    the smallest over the symmetries (ADD with the part's known symmetries)."""
    (Re, te), (Rg, tg) = _pose(R_est, t_est, "R_est, t_est"), _pose(R_gt, t_gt, "R_gt, t_gt")
    p = _points(points)
    d = np.linalg.norm(p @ Re.T + te - _under_symmetries(Rg, tg, p, symmetries), axis=2)
    return float(d.mean(axis=1).min())


def adds(R_est, t_est, R_gt, t_gt, points):
    """``float`` metres: the mean, over the model ``points`` under the truth, of the distance
    to the closest model point under the estimate (ADD-S, bop_toolkit's ``adi``; symmetric by
    construction)."""
    (Re, te), (Rg, tg) = _pose(R_est, t_est, "R_est, t_est"), _pose(R_gt, t_gt, "R_gt, t_gt")
    p = _points(points)
    d, _ = cKDTree(p @ Re.T + te).query(p @ Rg.T + tg)
    return float(d.mean())


def visibility(dist_test, dist_model, delta=VSD_DELTA):
    """``(H, W) bool``: where the model (its distance image ``dist_model``, 0 or NaN where it
    is absent) is visible in the test image ``dist_test`` (0 or NaN where unknown): not behind
    the test surface by more than ``delta``, or the test distance unknown (BOP19's mode)."""
    dm = np.nan_to_num(np.asarray(dist_model, dtype=np.float64), nan=0.0)
    dt = np.nan_to_num(np.asarray(dist_test, dtype=np.float64), nan=0.0)
    if dm.shape != dt.shape:
        raise InputError(f"dist_model: shape {dm.shape}; expected the test image's {dt.shape}")
    return (dm > 0) & ((dm - dt <= delta) | (dt == 0))


def vsd(dist_est, dist_gt, dist_test, taus, delta=VSD_DELTA):
    """``(len(taus),) float64`` in [0, 1]: BOP's visible surface discrepancy for each
    misalignment tolerance ``taus`` (metres), from distance images (metres from the camera
    centre along the pixel's ray; 0 or NaN where absent) of the estimate, the ground truth and
    the test scene. 1 where neither is visible."""
    vis_gt = visibility(dist_test, dist_gt, delta)
    de = np.nan_to_num(np.asarray(dist_est, dtype=np.float64), nan=0.0)
    vis_est = visibility(dist_test, de, delta) | (vis_gt & (de > 0))
    inter, union = vis_gt & vis_est, vis_gt | vis_est
    taus = np.atleast_1d(np.asarray(taus, dtype=np.float64))
    n = int(union.sum())
    if n == 0:
        return np.ones(len(taus))
    diff = np.abs(np.nan_to_num(np.asarray(dist_gt, dtype=np.float64))[inter] - de[inter])
    only_one = n - int(inter.sum())
    return np.array([((diff >= tau).sum() + only_one) / n for tau in taus])


def match(errors, scores, threshold):
    """BOP's matching at one threshold.

    Parameters
    ----------
    errors : (E, G) float
        The error of every estimate against every ground-truth instance (of the same part;
        ``inf`` where not computed).
    scores : (E,) float
        The estimates' confidence.
    threshold : float
        An estimate is correct for a ground truth when its error is below this.

    Returns
    -------
    (E,) int64
        The ground truth each estimate is matched to, -1 for none. Estimates are taken by
        descending score (ties by order); each takes the unmatched ground truth with the
        smallest error under ``threshold``.
    """
    e = np.asarray(errors, dtype=np.float64)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if e.ndim != 2 or e.shape[0] != len(s):
        raise InputError(f"errors: shape {e.shape}; expected ({len(s)}, G), one row per estimate")
    out = np.full(len(s), -1, dtype=np.int64)
    taken = np.zeros(e.shape[1], dtype=bool)
    for k in sorted(range(len(s)), key=lambda k: (-s[k], k)):
        row = np.where(taken | ~(e[k] < threshold), np.inf, e[k])
        if row.size and np.isfinite(row.min()):
            g = int(np.argmin(row))
            out[k], taken[g] = g, True
    return out


def _for_targets(errors, scores, targets):
    """``(errors, scores)`` as BOP matches them: only the ``targets`` (columns) can be matched,
    and only the best-scored estimates, as many as there are targets, take part (BOP19's
    ``n_top = -1``: per image and object, the number of target instances)."""
    e = np.array(errors, dtype=np.float64)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if e.ndim != 2 or e.shape[0] != len(s):
        raise InputError(f"errors: shape {e.shape}; expected ({len(s)}, G), one row per estimate")
    if not np.isfinite(s).all():
        raise InputError("scores: not all finite; expected a finite confidence per estimate")
    others = np.setdiff1d(np.arange(e.shape[1]), np.asarray(targets, dtype=np.int64))
    e[:, others] = np.inf
    top = np.argsort(-s, kind="stable")[:len(targets)]
    return e[top], s[top]


def recall(errors, scores, threshold, targets):
    """``float``: the share of the ground-truth instances ``targets`` (column indices of
    ``errors``; BOP's targets are the instances at least 10% visible) that an estimate is
    matched to at ``threshold`` (:func:`match`, among the targets only and the best-scored
    estimates, as many as the targets: :func:`_for_targets`). NaN without targets."""
    targets = list(targets)
    if not targets:
        return float("nan")
    e, s = _for_targets(errors, scores, targets)
    matched = set(int(g) for g in match(e, s, threshold) if g >= 0)
    return float(np.mean([g in matched for g in targets]))


def average_recall(errors, scores, thresholds, targets):
    """``float``: the mean of :func:`recall` over ``thresholds``. ``errors`` may also be
    ``(T, E, G)``, one error matrix per threshold (VSD: one per tolerance tau, each taken at
    every threshold theta)."""
    e = np.asarray(errors, dtype=np.float64)
    stack = e if e.ndim == 3 else e[None]
    return float(np.mean([recall(m, scores, th, targets) for m in stack for th in thresholds]))
