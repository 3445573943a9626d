"""Interpreting one region with a representative attitude's work model: which of the work
model's regions it is, and the attitudes that would put that region there.

Shared by the tree compiler (which measures the rules on its synthetic observations) and the
recognizer (which applies them to a scene's regions), so both read a work model the same way:

- :class:`RegionView`: what the direction and rotation rules use of an observed region
  (:func:`region_view` computes it from the maps);
- :class:`WorkRegion`: one region of a work model, as the tree file stores it;
- :func:`interpretations`: A1 (the mean normal onto the work region's), A4 (the best circular
  shifts of d(theta)) and A3 (the skew for the end), both ends of each, for every work region
  whose face inertia is close to the observed one, and A7's turns of a cylindrical one: the
  first is the answer of A1 + A4 + A3 alone, the rest are what the edges (A6, :func:`choose`)
  and the brother regions (A3, :func:`choose_by_brothers`) choose among;
- :func:`attitude_scores` and :func:`best_group`: L5 and L7, which attitude's edges explain a
  region (L7: the edges of the candidates that put the surface classes where they are seen).

The constants that shape the candidates and the choices are recorded in a tree's settings
(:data:`CHOICE_SETTINGS`), so a recognizer can check it applies the rules as compiled.
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError
from scenes.transforms import axis_angle_matrix
from vision.attitude import attitudes_from_region, candidate_axes
from vision.edge_distribution import (DECISIVE, DISTINCT_DEG, MIN_EDGES, EdgeModels, choose_by_edges, decide,
                                     distinct)
from vision.features import (axis_skew, canonical_axis, face_inertia, face_shape, mask_moments, mean_normal,
                             region_pixel, shape_coverage, surface_classes)

SHAPE_BINS = 72  # the rotation rule's face shape: 5 deg bins
A4_CANDIDATES = 3  # circular shifts of d(theta) offered to A6, best first
REGION_SLACK = 0.1  # work regions whose inertia distance is this close to the nearest's are candidates too
CURVED = 0.5  # a work region at least this cylindrical gets A7's turns about its axis
SPREAD_MIN = 0.01  # normals spread enough to give a cylinder's axis (WorkRegion.turn_axis)
A7_TURNS_DEG = tuple(float(x) for x in np.arange(-40.0, 41.0, 10.0) if x != 0)  # about a cylindrical region's axis


@dataclass(frozen=True, eq=False)
class RegionView:
    """One observed region, as the direction and rotation rules use it.

    Attributes
    ----------
    inertia : (2,) float64
        ``[sqrt(area) m, elongation]`` of its original face inertia.
    mean_normal : (3,) float64
        EGI mass centre, camera frame.
    axis : float
        Canonical axis (:func:`vision.features.canonical_axis`), radians in the image.
    shape : (72,) float64
        Face shape ``d(theta)`` from the image x axis.
    coverage : float
        The fraction of ``shape``'s bins with a boundary point (:func:`vision.features.shape_coverage`).
    skew : float
        Skewness of its area along ``axis`` (:func:`vision.features.axis_skew`).
    mask : (H, W) bool
        Its pixels.
    centroid : (2,) float64
        Its mass centre ``(u, v)``, pixels.
    pixel : float
        Metres per pixel at it (:func:`vision.features.region_pixel`).
    centre : (3,) float64
        Mean of its surface points, metres, camera frame (NaN where it has no depth).
    surface : (4,) float64
        Its surface characteristic distribution (:func:`vision.features.surface_characteristics`).
    needles : (M, 3) float64
        Up to ``NEEDLE_SAMPLE`` of its unit normals, camera frame, evenly over its pixels.
    class_centres : (4, 3) float64
        Mean surface point of each surface characteristic class, metres, camera frame (NaN
        for a class under ``CLASS_SHARE`` of its pixels, or without depth).
    """

    inertia: np.ndarray
    mean_normal: np.ndarray
    axis: float
    shape: np.ndarray
    coverage: float
    skew: float
    mask: np.ndarray
    centroid: np.ndarray
    pixel: float
    centre: np.ndarray
    surface: np.ndarray
    needles: np.ndarray
    class_centres: np.ndarray


NEEDLE_SAMPLE = 128  # normals kept of a region for A2
CLASS_SHARE = 0.1  # a surface class with less of a region's pixels has no centre (A5)


def region_view(labels, label, normals, depth, K):
    """:class:`RegionView` of region ``label`` of ``labels`` ((H, W) int), from the needle map
    ``normals`` ((H, W, 3), camera frame), the z-depth ``depth`` ((H, W) metres, NaN where none)
    and the intrinsics ``K`` ((3, 3))."""
    mask = np.asarray(labels) == label
    pixel = region_pixel(mask, depth, K)
    n = mean_normal(normals[mask], pixel)
    classes = surface_classes(normals, mask, pixel)
    fi = face_inertia(mask, n, pixel)
    axis = canonical_axis(mask, n, pixel)
    return RegionView(np.array([np.sqrt(fi.area), fi.elongation]), n, axis,
                      face_shape(mask, n, pixel, bins=SHAPE_BINS, reference=0.0),
                      shape_coverage(mask, n, pixel, bins=SHAPE_BINS, reference=0.0), axis_skew(mask, n, axis), mask,
                      mask_moments(mask).centroid, float(pixel), surface_centre(mask, depth, K),
                      np.bincount(classes[classes >= 0], minlength=4)[:4] / max(int((classes >= 0).sum()), 1),
                      _needles(normals, mask), _class_centres(classes, depth, K))


def _needles(normals, mask):
    n = np.asarray(normals, dtype=np.float64)[np.asarray(mask)]
    n = n[np.linspace(0, len(n) - 1, min(len(n), NEEDLE_SAMPLE)).round().astype(int)] if len(n) else n.reshape(0, 3)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def _class_centres(classes, depth, K):
    total = max(int((classes >= 0).sum()), 1)
    return np.array([surface_centre(classes == c, depth, K) if (classes == c).sum() >= CLASS_SHARE * total
                     else np.full(3, np.nan) for c in range(4)])


def region_points(mask, depth, K, *, limit=None):
    """``(N, 3) float64``: the camera-frame surface points of the pixels of ``mask`` with a
    depth (``depth`` (H, W) z-depth, NaN where none; ``K`` the intrinsics), row-major, evenly
    subsampled to ``limit`` when given."""
    v, u = np.nonzero(np.asarray(mask) & np.isfinite(depth))
    return pixel_points(v, u, depth, K, limit=limit)


def pixel_points(v, u, depth, K, *, limit=None):
    """``(N, 3) float64``: the camera-frame surface points of pixels (rows ``v``, columns ``u``,
    each with a depth), as :func:`region_points`."""
    if limit is not None and len(u) > limit:
        keep = np.linspace(0, len(u) - 1, limit).round().astype(int)
        v, u = v[keep], u[keep]
    z = np.asarray(depth, dtype=np.float64)[v, u]
    rays = np.stack([u, v, np.ones(len(u))], axis=1) @ np.linalg.inv(np.asarray(K, dtype=np.float64)).T
    return rays * z[:, None]


def surface_centre(mask, depth, K):
    """``(3,) float64``: the mean of the surface points of the pixels of ``mask`` with a depth,
    metres, camera frame (``depth`` (H, W) z-depth; ``K`` the intrinsics); NaN when none has."""
    p = region_points(mask, depth, K)
    return p.mean(axis=0) if len(p) else np.full(3, np.nan)


@dataclass(frozen=True, eq=False)
class WorkRegion:
    """One region of a representative attitude's work model.

    Attributes
    ----------
    index : int
        Its place among the work model's regions (0: the target's).
    inertia : (2,) float64
        As :attr:`RegionView.inertia`.
    normal, axis : (3,) float64
        Its mean normal and its canonical axis, object frame.
    plane_angle : float
        Radians in its face plane from the image x axis to its axis, at the representative attitude.
    shape : (72,) float64
    coverage, skew : float
        As in :class:`RegionView`, at the representative attitude.
    edges : vision.edge_distribution.EdgeModels
        Its half-turn edges from the directions of the attitude's range.
    centre : (3,) float64
        Mean of its surface points at the representative attitude, metres, object frame.
    surface : (4,) float64
        Its surface characteristic distribution at the representative attitude.
    needles : (M, 3) float64
        Its normals there (:attr:`RegionView.needles`), object frame.
    class_centres : (4, 3) float64
        Its surface classes' mean points there, metres, object frame (NaN where absent).
    """

    index: int
    inertia: np.ndarray
    normal: np.ndarray
    axis: np.ndarray
    plane_angle: float
    shape: np.ndarray
    coverage: float
    skew: float
    edges: EdgeModels
    centre: np.ndarray
    surface: np.ndarray
    needles: np.ndarray
    class_centres: np.ndarray

    @property
    def curved(self):
        """``bool``: mostly cylindrical (its mean normal then moves with the viewer)."""
        return bool(self.surface[1] >= CURVED)

    @property
    def turn_axis(self):
        """``(3,) float64``: the line A7 turns a cylindrical region about, object frame: the
        direction its normals are all perpendicular to (the smallest of their scatter's
        eigenvectors), where they spread enough to tell (the middle eigenvalue at least
        ``SPREAD_MIN`` of their total), else its canonical axis."""
        n = self.needles
        if len(n) >= 3:
            evals, evecs = np.linalg.eigh(n.T @ n)
            if evals[1] >= SPREAD_MIN * evals.sum():
                return evecs[:, 0]
        return self.axis

    @classmethod
    def from_work_model(cls, work_model, k):
        """Region ``k`` of a work model (the tree file's ``region<k>_*`` entries)."""
        p = f"region{k}_"
        try:
            return cls(k, np.asarray(work_model[p + "inertia"], dtype=np.float64),
                       np.asarray(work_model[p + "normal"], dtype=np.float64),
                       np.asarray(work_model[p + "axis"], dtype=np.float64),
                       float(np.asarray(work_model[p + "plane_angle"]).ravel()[0]),
                       np.asarray(work_model[p + "shape"], dtype=np.float64),
                       float(np.asarray(work_model[p + "coverage"]).ravel()[0]),
                       float(np.asarray(work_model[p + "skew"]).ravel()[0]),
                       EdgeModels.from_arrays(work_model[p + "edge_directions"], work_model[p + "edge_counts"],
                                              work_model[p + "edges"]),
                       np.asarray(work_model[p + "centre"], dtype=np.float64),
                       np.asarray(work_model[p + "surface"], dtype=np.float64),
                       np.asarray(work_model[p + "needles"], dtype=np.float64).reshape(-1, 3),
                       np.where(np.asarray(work_model[p + "class_present"], dtype=np.float64).reshape(4, 1) > 0,
                                np.asarray(work_model[p + "class_centres"], dtype=np.float64).reshape(4, 3), np.nan))
        except KeyError as e:
            raise InputError(f"work model: no {e.args[0]!r}; expected the region entries of a binpick.tree/1 "
                             "attitude") from None

    @staticmethod
    def all_of(work_model):
        """``list`` of every :class:`WorkRegion` of a work model, in order."""
        out = []
        while f"region{len(out)}_inertia" in work_model:
            out.append(WorkRegion.from_work_model(work_model, len(out)))
        return out


def inertia_distance(observed, model):
    """``float``: how far apart two face inertias ``[sqrt(area), elongation]`` are (relative size
    difference plus elongation difference)."""
    return float(abs(observed[0] - model[0]) / model[0] + abs(observed[1] - model[1]))


@dataclass(frozen=True, eq=False)
class Interpretation:
    """One way to read an observed region with a work model.

    Attributes
    ----------
    region : WorkRegion
        The work region it is taken for.
    R_cam_obj : (3, 3) float64
        The attitude that puts that work region there.
    axis : float
        Where it puts the work region's axis in the image, radians.
    rule : str
        ``A4`` (a shift of d(theta)) or ``A7`` (a turn about a cylindrical region's axis).
    """

    region: WorkRegion
    R_cam_obj: np.ndarray
    axis: float
    rule: str = "A4"


def interpretations(observed, regions, *, count=A4_CANDIDATES, slack=REGION_SLACK, turns=True):
    """``list`` of :class:`Interpretation` of ``observed`` (a :class:`RegionView`) with the work
    regions ``regions``; the first is A1 + A4 + A3's answer (the nearest inertia, the best shift,
    the end the skew gives), then its other end, then the next shifts and the other work regions
    within ``slack`` of the nearest inertia (a region that gives no attitude, its axis along its
    normal, is passed over).

    A7 (with ``turns``): a cylindrical work region's mean normal is wherever the sensor sees the
    cylinder best, so it moves with the viewer and A1 does not give the direction. For such a
    region the candidates also turn the work model about the cylinder's axis
    (:attr:`WorkRegion.turn_axis`) by ``A7_TURNS_DEG`` (the normal seen is then another of
    the cylinder's); the brother regions and the edges choose.
    """
    if not regions:
        raise InputError("regions: none; expected the work regions of an attitude")
    cost = [inertia_distance(observed.inertia, r.inertia) for r in regions]
    out = []
    for k in sorted(range(len(regions)), key=lambda k: (cost[k], k)):
        if cost[k] > min(cost) + slack:
            break
        r = regions[k]
        try:
            axes = candidate_axes(observed, r, r.plane_angle, count=count)
            both = [a for axis in axes for a in (axis, axis + np.pi)]  # each axis and its other end
            for a, R in zip(both, attitudes_from_region(observed.mean_normal, both, r.normal, r.axis)):
                out.append(Interpretation(r, R, a))
            if turns and r.curved:
                for turn in A7_TURNS_DEG:
                    Q = axis_angle_matrix(r.turn_axis, np.radians(turn))
                    for a, R in zip(both[:2], attitudes_from_region(observed.mean_normal, both[:2], Q @ r.normal,
                                                                    Q @ r.axis)):
                        out.append(Interpretation(r, R, a, "A7"))
        except InputError:
            continue
    return out


def pose(candidate, target):
    """``(4, 4) float64`` T_cam_obj of ``candidate`` for the observed ``target``: its attitude,
    placed so that its work region's centre falls on the target's (:func:`placed`)."""
    T = np.eye(4)
    T[:3, :3] = candidate.R_cam_obj
    T[:3, 3] = placed(candidate, target, np.zeros(3))
    return T


BROTHER_REACH = 0.5  # a brother region matches a predicted one within this times the latter's sqrt(area)


def placed(candidate, target, points):
    """``(..., 3) float64``: object-frame ``points`` (metres) in the camera frame, where
    ``candidate`` puts them: turned by its attitude and moved so that its work region's centre
    falls on the observed ``target``'s."""
    R = candidate.R_cam_obj
    return np.asarray(points, dtype=np.float64) @ R.T + (target.centre - R @ candidate.region.centre)


def brother_support(brothers, target, candidate, regions):
    """``float`` in [0, 1]: the share of the observed ``brothers`` (other :class:`RegionView` of
    the part, with centres) whose centre lies where ``candidate`` (an :class:`Interpretation`
    of ``target``) puts a centre of one of the work model's other ``regions``, within
    ``BROTHER_REACH`` of that region's size: the position of the observable areas (rule A3 on
    the brother regions). NaN without brothers or depth."""
    seen = [b.centre for b in brothers if np.isfinite(b.centre).all()]
    if not seen or not np.isfinite(target.centre).all():
        return float("nan")
    predicted = [(placed(candidate, target, r.centre), BROTHER_REACH * r.inertia[0])
                 for r in regions if r is not candidate.region]
    if not predicted:
        return 0.0
    return float(np.mean([any(np.linalg.norm(c - p) <= reach for p, reach in predicted) for c in seen]))


def choose_by_brothers(brothers, target, candidates, regions):
    """``(kept, supports)``: the indices of ``candidates`` whose :func:`brother_support` is the
    best (all of them when none has one), and each candidate's support."""
    s = np.array([brother_support(brothers, target, c, regions) for c in candidates], dtype=np.float64)
    if not np.isfinite(s).any():
        return list(range(len(candidates))), tuple(s)
    best = np.nanmax(s)
    return [k for k in range(len(candidates)) if np.isfinite(s[k]) and s[k] >= best - 1e-9], tuple(s)


A2_DECISIVE_DEG = 2.0  # A2 decides when its best beats every rival by this mean angle
A5_DECISIVE = 0.003  # A5 decides when its best beats every rival by this many metres


def needle_misfit(target, candidate):
    """``float`` degrees: how far the observed normals of ``target``, turned into the object
    frame by ``candidate``, lie from the work region's normals (the mean angle to the nearest;
    rule A2, the extended Gaussian image compared as point sets). NaN without normals."""
    obs, model = target.needles, candidate.region.needles
    if not len(obs) or not len(model):
        return float("nan")
    cos = np.clip((obs @ candidate.R_cam_obj) @ model.T, -1.0, 1.0)  # rows: R^T n_obs . m
    return float(np.degrees(np.arccos(cos.max(axis=1))).mean())


def class_misfit(target, candidate):
    """``float`` metres: how far the observed surface classes' mean points lie from where
    ``candidate`` puts the work region's (mean over the classes both have, at least two of
    them; rule A5, the position of the surface characteristic distribution). NaN otherwise."""
    have = np.isfinite(target.class_centres).all(axis=1) & np.isfinite(candidate.region.class_centres).all(axis=1)
    if have.sum() < 2 or not np.isfinite(target.centre).all():
        return float("nan")
    predicted = placed(candidate, target, candidate.region.class_centres[have])
    return float(np.linalg.norm(predicted - target.class_centres[have], axis=1).mean())


def keep_by_misfit(misfits, decisive):
    """``list`` of the indices of ``misfits`` (one per candidate) within ``decisive`` of the
    smallest: the candidates a rule leaves (A2, A5; a half turn about a planar face's normal,
    for one, leaves its normals where they were, so such rules narrow the set and the edges
    choose in it). A candidate the rule cannot measure (NaN) is kept: the rule says nothing
    against it."""
    m = np.asarray(misfits, dtype=np.float64)
    if not np.isfinite(m).any():
        return list(range(len(m)))
    best = np.nanmin(m)
    return [k for k in range(len(m)) if not np.isfinite(m[k]) or m[k] <= best + decisive]


def choose(edges, direction, observed, candidates):
    """:class:`vision.edge_distribution.EdgeChoice` among ``candidates`` (:func:`interpretations`)
    by their work regions' edges on the edge map (rule A6)."""
    return choose_by_edges(edges, direction, [(c.region.edges, c.R_cam_obj, c.axis) for c in candidates],
                           observed.centroid, observed.mean_normal, observed.pixel)


def kept_then_edges(kept, choice, candidates):
    """Index of the candidate the edges (A6) choose among those ``kept`` by an earlier rule
    (the first of them when the edges do not decide), on the supports ``choice``
    (:func:`choose` over all the candidates) already measured."""
    return kept[decide([choice.supports[k] for k in kept], [candidates[k].R_cam_obj for k in kept]).index]


WAYS = (None, "A6", "brothers", "brothers+A6", "A2+A6", "A5+A6")  # how a tree chooses among the candidates


def determine(way, candidates, edges, observed, brothers, regions, *, choice=None):
    """``(index, how)``: the candidate of ``candidates`` that ``way`` (one of :data:`WAYS`, the
    ``choice`` a tree adopted for the attitude, :mod:`tree.edge_rules`) chooses: None keeps
    A1 + A4 + A3's (the first); ``A6`` the edges' choice; ``brothers`` the first of those the
    brother regions (:class:`RegionView` with centres) support best; ``brothers+A6``, ``A2+A6``
    and ``A5+A6`` the edges' choice among those the brothers, the normals or the surface
    classes leave. ``edges`` is ``(edge map, direction)``; ``choice``, :func:`choose`'s answer
    when already measured (the compiler measures every way on one edge search); ``how`` holds
    the supports measured."""
    if way not in WAYS:
        raise InputError(f"choice: {way!r}; expected one of {', '.join(str(w) for w in WAYS)}")
    if way is None:
        return 0, {}
    choice = choice if choice is not None else choose(*edges, observed, candidates)
    how = {"edge_supports": [None if not np.isfinite(x) else float(x) for x in choice.supports],
           "edges_decided": bool(choice.decided)}
    if way == "A6":
        return choice.index, how
    if way in ("brothers", "brothers+A6"):
        kept, supports = choose_by_brothers(brothers, observed, candidates, regions)
        how["brother_supports"] = [None if not np.isfinite(x) else float(x) for x in supports]
    else:
        misfit, tol = (needle_misfit, A2_DECISIVE_DEG) if way == "A2+A6" else (class_misfit, A5_DECISIVE)
        kept = keep_by_misfit([misfit(observed, c) for c in candidates], tol)
    how["kept"] = list(kept)
    return (kept[0] if way == "brothers" else kept_then_edges(kept, choice, candidates)), how


def rivals(candidates, k):
    """Indices of the candidates that are another attitude than candidate ``k`` (more than
    ``DISTINCT_DEG`` away)."""
    return [j for j, c in enumerate(candidates) if distinct(c.R_cam_obj, candidates[k].R_cam_obj)]


def attitude_scores(edges, direction, observed, regions_by_attitude, *, rule="L5"):
    """``dict`` attitude -> float: how well each attitude's edges explain ``observed``; NaN where
    the rule cannot say.

    ``rule`` ``"L5"`` (the edge distribution): the best edge support
    (:func:`vision.edge_distribution.edge_support`) of any of the attitude's
    :func:`interpretations`; NaN where none had edges to search for. ``"L7"`` (the edges
    relative to the surface characteristic distribution): the best edge support among the
    interpretations that put the work region's surface classes where they are seen
    (:func:`class_misfit` within ``A5_DECISIVE`` of the best); NaN where the classes' positions
    cannot be compared (fewer than two classes seen, or none in the work model). ``"both"``:
    ``{"L5": ..., "L7": ...}`` from one edge search.

    ``regions_by_attitude`` maps each candidate attitude (its shape group index) to its work
    regions (:meth:`WorkRegion.all_of`)."""
    if rule not in ("L5", "L7", "both"):
        raise InputError(f"attitude_scores: rule {rule!r} is not one of 'L5', 'L7', 'both'")
    out = {"L5": {}, "L7": {}}
    for a, regions in regions_by_attitude.items():
        candidates = interpretations(observed, regions, turns=False)
        s = np.array(choose(edges, direction, observed, candidates).supports if candidates else [], dtype=np.float64)
        out["L5"][a] = float(np.nanmax(s)) if np.isfinite(s).any() else float("nan")
        misfits = np.array([class_misfit(observed, c) for c in candidates], dtype=np.float64)
        if not np.isfinite(misfits).any():
            out["L7"][a] = float("nan")
            continue
        kept = [k for k in keep_by_misfit(misfits, A5_DECISIVE) if np.isfinite(misfits[k])]
        out["L7"][a] = float(np.nanmax(s[kept])) if np.isfinite(s[kept]).any() else float("nan")
    return out if rule == "both" else out[rule]


def best_group(scores, groups, *, decisive=DECISIVE):
    """Index of the group of attitudes (``groups``: sequence of sequences of attitudes) whose best
    score (:func:`attitude_scores`) beats every other group's best by at least ``decisive``, or
    None (undecided, or an attitude without a score: it cannot be ruled out)."""
    if any(not np.isfinite(scores[a]) for g in groups for a in g):
        return None
    best = [max(scores[a] for a in g) for g in groups]
    k = int(np.argmax(best))
    if len(groups) > 1 and all(best[k] - b >= decisive for j, b in enumerate(best) if j != k):
        return k
    return None


def best_attitude(scores, *, decisive=DECISIVE):
    """The attitude of ``scores`` (:func:`attitude_scores`) whose score beats every other's by at
    least ``decisive``, or None (see :func:`best_group`)."""
    attitudes = sorted(scores)
    k = best_group(scores, [[a] for a in attitudes], decisive=decisive)
    return None if k is None else attitudes[k]


CHOICE_SETTINGS = {"a4_candidates": A4_CANDIDATES, "region_slack": REGION_SLACK, "curved": CURVED,
                   "a7_turns_deg": list(A7_TURNS_DEG), "spread_min": SPREAD_MIN, "brother_reach": BROTHER_REACH,
                   "decisive": DECISIVE, "a2_decisive_deg": A2_DECISIVE_DEG, "a5_decisive_m": A5_DECISIVE,
                   "needle_sample": NEEDLE_SAMPLE, "class_share": CLASS_SHARE, "distinct_deg": DISTINCT_DEG,
                   "min_edges": MIN_EDGES, "l5_turns": False}
