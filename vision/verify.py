"""Verification and refinement of a region's candidate poses against the measured maps: step 4
of :mod:`vision.recognize` (not in the paper).

- :func:`hypotheses` and :func:`verify`: the poses to choose among (the tree's answer first,
  repeats under the part's symmetries left out) and the choice, each hypothesis checked by
  :class:`vision.depth_check.DepthCheck` in :mod:`vision.workers`;
- :func:`refine` and :func:`explained`: without verification, an ICP of the part's surface onto
  the target region's points, and the share of them it explains.
"""

import numpy as np
from scipy.spatial import cKDTree

from scenes.errors import InputError
from scenes.transforms import invert_transform
from vision.attitude import attitudes_from_region
from vision.depth_check import _damped_step, _turn_deg
from vision.interpretation import Interpretation, inertia_distance, interpretations, pose

INLIER_M = 0.002  # a region point within this of the fitted surface is explained
ICP_ITERATIONS = 12
ICP_MAX_SHIFT_M = 0.01  # the refinement is refused beyond this shift of the region's centre ...
ICP_MAX_TURN_DEG = 12.0  # ... or this turn
VERIFY_FITTED = 8  # the hypotheses best checked after their edge shift that are fitted coarsely
VERIFY_REFINED = 4  # ... and the best of those fitted finely, then checked again
DISTINCT = 0.1  # a refined candidate this far from the pose chosen (MSSD over the part's span) reads it otherwise
VERIFY_MODES = ("none", "attitude", "all", "sweep")
SWEEP_DEG = 15.0  # the sweep's turns about the observed normal
VERIFY_INERTIA = 0.5  # in "all", attitudes whose nearest work region is this close in face inertia
SLIDE_MIN_M = 0.004  # the sweep slides a fragment of a face to the face's ends where they lie this far off
FACE_DEG = 10.0  # a model sample within this of a planar work region's normal, and ...
FACE_M = 0.001  # ... this close to its plane, is on its face


def refine(T_cam_obj, observed, model_points, model_normals, *, iterations=ICP_ITERATIONS):
    """``(T_cam_obj, info)``: the pose after a damped point-to-plane ICP of the model surface
    (object-frame samples and normals) onto the ``observed`` camera-frame points
    (:mod:`vision.recognize`, step 4). ``info``: the RMS before and after, the shift and turn it made, and
    whether it was kept."""
    T0 = np.asarray(T_cam_obj, dtype=np.float64)
    if len(observed) < 10:
        return T0, {"kept": False, "reason": "fewer than 10 region points with depth"}

    def residuals(T):
        q = model_points @ T[:3, :3].T + T[:3, 3]
        n = model_normals @ T[:3, :3].T
        facing = (n * q).sum(axis=1) < 0  # seen from the camera at the origin
        if facing.sum() < 10:
            return None
        q, n = q[facing], n[facing]
        d, j = cKDTree(q).query(observed)
        return q[j], n[j], d

    T, first = T0.copy(), None
    for _ in range(iterations):
        r = residuals(T)
        if r is None:
            break
        q, n, d = r
        if first is None:
            first = float(np.sqrt(np.mean(np.minimum(d, 3 * INLIER_M) ** 2)))
        keep = d <= max(3 * INLIER_M, 2.5 * float(np.median(d)))
        q, n, p = q[keep], n[keep], observed[keep]
        if len(p) < 10:
            break
        # minimise sum (n . (dR q + dt - p))^2 over a small turn w (dR = I + [w]x) and shift dt,
        # the model moving onto the points: row [q x n, n], target n . (p - q)
        T, angle, shift = _damped_step(np.hstack([np.cross(q, n), n]), (n * (p - q)).sum(axis=1), T)
        if angle < 1e-5 and shift < 1e-6:
            break
    r = residuals(T)
    if r is None or first is None:
        return T0, {"kept": False, "reason": "no model surface faces the camera"}
    last = float(np.sqrt(np.mean(np.minimum(r[2], 3 * INLIER_M) ** 2)))
    centre = observed.mean(axis=0)
    moved = invert_transform(T0) @ np.append(centre, 1.0)
    shift = float(np.linalg.norm((T @ moved)[:3] - centre))
    turn = _turn_deg(T, T0)
    kept = bool(last < first and shift <= ICP_MAX_SHIFT_M and turn <= ICP_MAX_TURN_DEG)
    info = {"kept": kept, "rms_before_m": first, "rms_after_m": last, "shift_m": shift, "turn_deg": turn}
    return (T if kept else T0), info


def explained(T_cam_obj, points, model_points, model_normals):
    """``float`` in [0, 1]: the share of the camera-frame ``points`` within :data:`INLIER_M` of
    the model surface at ``T_cam_obj``."""
    if not len(points):
        return 0.0
    q = model_points @ T_cam_obj[:3, :3].T + T_cam_obj[:3, 3]
    n = model_normals @ T_cam_obj[:3, :3].T
    d, j = cKDTree(q).query(points)
    plane = np.abs(((points - q[j]) * n[j]).sum(axis=1))
    return float(np.mean((plane <= INLIER_M) & (d <= 3 * INLIER_M + 0.003)))


def _distinct_poses(poses, *, symmetries=None, degrees=3.0, metres=0.003):
    """Indices of ``poses`` ((4, 4) each) with near repeats (within the turn and shift) left out;
    ``symmetries`` ((K, 3, 3), the part's rotations about its origin): a pose turned by one of
    them puts the same surface in the same place, and repeats too."""
    P = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
    R = P[:, :3, :3]
    group = [np.eye(3)]  # exact repeats, whatever the symmetries hold
    if symmetries is not None:
        group += list(np.asarray(symmetries, dtype=np.float64).reshape(-1, 3, 3))
    # the cos of the least turn between each two, over the symmetries: trace(R_b^T R_a S) = 1 + 2 cos
    cos = np.full((len(P), len(P)), -1.0)
    flat = R.reshape(-1, 9).T
    for S in group:
        np.maximum(cos, ((R @ S).reshape(-1, 9) @ flat - 1) / 2, out=cos)
    t = P[:, :3, 3]
    sq = (t * t).sum(axis=1)
    near = (cos >= np.cos(np.radians(degrees)) - 1e-12) & (sq[:, None] + sq[None] - 2 * t @ t.T <= metres**2 + 1e-12)
    keep = []
    for k in range(len(P)):
        if not near[k, keep].any():
            keep.append(k)
    return keep


def _face(model, r):
    """``(axes (2, 3), lo (2,), hi (2,))``: the face of planar work region ``r`` on the model's
    dense samples, its principal axes in its plane (object frame, about the face's centroid) and
    its extent along them from ``r.centre``; None for a curved region, or where too few samples
    lie on its plane (a region whose centre is off every face, as some of knob_plate's are)."""
    cache = model.__dict__.setdefault("_faces", {})
    hit = cache.get(id(r))
    if hit is None or hit[0] is not r:  # keyed by identity; the region is kept so its id is not reused
        P, N = model.dense_points, model.dense_normals
        on = (N @ r.normal >= np.cos(np.radians(FACE_DEG))) & (np.abs((P - r.centre) @ r.normal) <= FACE_M)
        face = None
        if not r.curved and on.sum() >= 10:
            Q = P[on] - r.centre
            Q -= np.outer(Q @ r.normal, r.normal)
            C = Q - Q.mean(axis=0)
            _, vecs = np.linalg.eigh(C.T @ C)
            axes = vecs[:, [2, 1]].T  # the major, then the minor axis in the plane
            proj = Q @ axes.T
            face = (axes, proj.min(axis=0), proj.max(axis=0))
        hit = cache[id(r)] = (r, face)
    return hit[1]


def _slides(model, r, R, points):
    """Object-frame offsets of the point the observed region's centre falls on, from ``r``'s
    centre, along its face's major axis: where a fragment of the face (camera-frame
    ``points``) at turn ``R`` fits at either end of the face; [] when it fills the face."""
    return _slides_of_turns(model, r, np.asarray(R)[None], points)[0]


def _slides_of_turns(model, r, Rs, points):
    """:func:`_slides` at each of the turns ``Rs`` ((K, 3, 3)), from one pass over the points."""
    face = _face(model, r)
    if face is None or points is None or len(points) < 10:
        return [[] for _ in Rs]
    axes, lo, hi = face
    x = (points - points.mean(axis=0)) @ (Rs @ axes[0]).T  # (P, K): along the face's major axis at each turn
    below, above = np.percentile(x, [2, 98], axis=0)
    out = []
    for b, a in zip(below, above):
        # the region's centre lies between lo - below and hi - above along the axis
        ends = [v for v in (lo[0] - float(b), hi[0] - float(a)) if abs(v) >= SLIDE_MIN_M]
        out.append([v * axes[0] for v in ends] if (hi[0] - float(a)) - (lo[0] - float(b)) >= SLIDE_MIN_M else [])
    return out


def slid(T_cam_obj, offset):
    """``T_cam_obj`` moved so that the camera-frame point its object point ``p`` showed, its
    object point ``p + offset`` shows: the part slid by ``-offset`` along itself."""
    S = np.array(T_cam_obj, dtype=np.float64)
    S[:3, 3] -= S[:3, :3] @ np.asarray(offset, dtype=np.float64)
    return S


def hypotheses(model, view, first, attitude, mode, points=None):
    """``(hypotheses, attitudes)``: the poses verification chooses among, each ``(T, attitude,
    rule)``, the tree's answer ``first`` first (:mod:`vision.recognize`, step 4). In ``sweep``,
    each turn of a planar work region is also tried with the region's centre at either end of
    the face's major axis (:func:`_slides`, from the region's camera-frame ``points``): a
    region cut by a shadow, an occluder or a hole is a fragment of its face, and its centre is
    not the face's."""
    hyps = [(first, attitude, "tree")]
    if mode == "attitude":
        attitudes = [attitude]
    elif mode == "sweep":
        attitudes = sorted(model.regions)
    else:
        attitudes = [a for a in sorted(model.regions) if a == attitude or min(
            inertia_distance(view.inertia, r.inertia) for r in model.regions[a]) <= VERIFY_INERTIA]
    for a in attitudes:
        for c in interpretations(view, model.regions[a]):
            hyps.append((pose(c, view), a, c.rule))
    if mode == "sweep":  # every work region of every attitude, turned about the observed normal
        angles = np.radians(np.arange(0.0, 360.0, SWEEP_DEG))
        for a in attitudes:
            for r in model.regions[a]:
                try:
                    Rs = attitudes_from_region(view.mean_normal, angles, r.normal, r.axis)
                except InputError:
                    continue
                for angle, R, offsets in zip(angles, Rs, _slides_of_turns(model, r, Rs, points)):
                    T = pose(Interpretation(r, R, angle, "sweep"), view)
                    hyps.append((T, a, "sweep"))
                    hyps += [(slid(T, o), a, "slide") for o in offsets]
    keep = _distinct_poses([h[0] for h in hyps], symmetries=model.repeats)
    return [hyps[k] for k in keep], attitudes


def verify(model, workers, view, region, first, attitude, *, mode="sweep", points=None):
    """``(T, attitude, check, info)``: the pose the maps support best among the
    :func:`hypotheses`, in three stages, each scored by the depth check times the edge support
    (``workers``: a :class:`vision.workers.Workers` holding the scene's :class:`~vision.depth_check.DepthCheck`):
    every hypothesis is moved by its edge shift (:meth:`~vision.depth_check.DepthCheck.edge_shift`) and checked
    coarsely (:meth:`~vision.depth_check.DepthCheck.placed`); the best :data:`VERIFY_FITTED` are fitted coarsely,
    moved by their edges again and checked coarsely (:meth:`~vision.depth_check.DepthCheck.fit_and_check`); the best
    :data:`VERIFY_REFINED` of those are fitted finely (the fit held to :data:`~vision.depth_check.FIT_MAX_SHIFT_M` /
    :data:`~vision.depth_check.FIT_MAX_TURN_DEG` of the shifted hypothesis, the edges' move after it to
    :data:`~vision.depth_check.FIT_EDGE_REACH_PX`) and checked, and so are the same hypothesis before the fits and
    after the coarse fit: the best of the three is the hypothesis's answer.
    ``points``: the region's camera-frame points, for the sweep's slides (:func:`hypotheses`).
    ``info["tree_first_score"]``: the first stage's score of the tree's answer; ``info["runner_up"]``: the best
    score of the refined answers that put the part elsewhere (:func:`runner_up`)."""
    hyps, attitudes = hypotheses(model, view, first, attitude, mode, points)
    region_half = workers.check.half_pixels(region)
    placed = workers.placed([T for T, _, _ in hyps], region_half)
    first_stage = sorted(((depth * sup, k) for k, (_, sup, depth) in enumerate(placed)), key=lambda x: (-x[0], x[1]))
    chosen = [k for _, k in first_stage[:VERIFY_FITTED]]
    fitted = dict(zip(chosen, workers.fitted((placed[k][0], region, True, None, ()) for k in chosen)))
    second = sorted(((v["score"], k) for k, (_, v) in fitted.items()), key=lambda x: (-x[0], x[1]))
    refined = [k for _, k in second[:VERIFY_REFINED]]
    best = None
    jobs = ((fitted[k][0], region, False, placed[k][0], (placed[k][0], fitted[k][0])) for k in refined)
    answers = list(zip(refined, workers.fitted(jobs)))
    for k, (T, v) in answers:
        if best is None or v["score"] > best[0]["score"]:
            best = (v, T, hyps[k][1], k, hyps[k][2])
    v, T, a, k, rule = best
    runner = runner_up(model, T, [(U, w["score"]) for _, (U, w) in answers])
    info = {"mode": mode, "hypotheses": len(hyps), "attitudes": [f"S{x + 1}" for x in attitudes],
            "tree_first_score": next(s for s, j in first_stage if j == 0), "chosen_hypothesis": k,
            "chosen_rule": rule, "chosen_attitude": f"S{a + 1}", "kept_tree": bool(k == 0), "score": v["score"],
            "depth_score": v["depth_score"], "edge_support": v["edge_support"], "agree": v["agree"],
            "contradict": v["contradict"], "region_covered": v["region_covered"], "runner_up": runner}
    return T, a, v, info


def runner_up(model, T, answers):
    """``float``: the best score of ``answers`` (``(pose, score)`` pairs) whose pose puts the part
    elsewhere than ``T`` does (MSSD through the part's symmetries at least :data:`DISTINCT` of its
    span, ``model.span``); 0 when none does. A region two readings explain nearly as well is an
    ambiguous one: the confidence of its detection (:func:`vision.recognize.confidence`) is
    lowered by it."""
    from sim.metrics import mssd

    vertices = np.asarray(model.part.mesh.vertices)
    apart = [score for U, score in answers
             if mssd(U[:3, :3], U[:3, 3], T[:3, :3], T[:3, 3], vertices, model.symmetries) >= DISTINCT * model.span]
    return float(max(apart, default=0.0))
