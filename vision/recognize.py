"""Recognition: the interpretation tree applied to a scene's maps, from target regions to 6D
poses (the paper's "Applying the interpretation tree").

For each target region, in the order of the strategy (:func:`targets`: highest first, as the
paper picks the top of the pile, or largest first):

1. **Classification.** The region's features (:func:`vision.features.region_description`, with
   the regions near it as its brothers) go down the tree's classification nodes: a threshold
   split compares one feature with its threshold; an L5 / L7 ``compare`` node asks which side's
   attitudes' edges explain the region best (:func:`vision.interpretation.attitude_scores`).
   A leaf is one representative attitude (its class: symmetric twins are one). An ambiguous
   leaf (the paper's "beyond the scope") is still read, by the attitude of the set whose edges
   explain the region best, and the detection says so and scores lower.
2. **Direction and rotation.** :func:`vision.interpretation.interpretations` (A1 + A4 + A3 first,
   then the other candidates) and the choice the tree adopted for that attitude
   (:func:`vision.interpretation.determine`).
3. **Position** from the depth map: the work region's surface centre onto the region's
   (:func:`vision.interpretation.placed`).
4. **Verification and refinement within the group** (not in the paper; ``verify_mode``): the
   attitude so far is continuous (A1 takes the region's mean normal, not a dome direction),
   but it carries the needle map's error, the region centre's bias under occlusion (a region
   is often a piece of a face), and the half turn or the class the tree could not settle. The
   hypotheses (:func:`vision.verify.hypotheses`) are the tree's answer and the other candidates
   of its attitude. In ``all`` they add those of every attitude whose work regions look like the
   region; in ``sweep`` (the default) every work region of every attitude, turned about the
   observed normal, each planar one also with the region's centre at either end of its face
   (a fragment of a face is not centred on it).
   :func:`vision.verify.verify` slides each one along the image to where its predicted edges lie
   on the edge map (:meth:`vision.depth_check.DepthCheck.edge_shift`). It then fits the best of them
   to the maps (:meth:`vision.depth_check.DepthCheck.fit`: a point-to-plane ICP of the part's
   predicted visible surface onto the stereo depth, pulled onto the needle map's normals), and
   lets the edges put each fit back across the image. The pose kept is the one the sensor
   supports best (:meth:`vision.depth_check.DepthCheck.score`, times the edge support). The
   hypotheses are verified by one forked worker per core (:mod:`vision.workers`); the poses do
   not depend on how many. With ``none``, the tree's answer is refined by an ICP on the
   region's points alone (:func:`vision.verify.refine`).

Each detection carries a confidence (the verification's score less half the best score of a
refined answer that puts the part elsewhere, :func:`confidence`; with ``none``, the share of the
region's points within ``INLIER_M`` of the fitted surface, halved for an ambiguous class), the
region, its attitude (the shape group its final pose shows the camera, :func:`shown_attitude`;
the tree's classification is kept beside it), and its trace: every node passed with its rule,
value and threshold, the candidates, the choice and the verification. A region that cannot be
read is reported with its reason; so is one whose best verified pose the maps barely support
(a score under ``min_score``, default :data:`MIN_SCORE`; measured in DEVELOPERS: none of 34
such detections on 12 scenes was correct).
Regions on the bin (its floor and walls, known from the calibration) are set aside first.
Regions that a well-verified detection explains are not tried again, and detections of one
part from several of its regions are merged: the best verified is kept (:func:`suppress`).

The world model for grasping (:func:`vision.world_model.obstacles`): the regions around a
detection that its part does not explain, each as the paper's dodecagonal prism from the bin
floor to its top, in the world frame.
"""

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from scenes.errors import InputError
from scenes.part import surface_samples
from vision.features import region_description
from vision.interpretation import (WorkRegion, attitude_scores, best_group, determine, interpretations, pixel_points,
                                   pose, region_view)
from vision.depth_check import VERIFY_POINTS, DepthCheck
from vision.verify import SWEEP_DEG, VERIFY_MODES, explained, refine, verify
from vision.workers import Workers, processes
from vision.world_model import obstacles

log = logging.getLogger(__name__)

STRATEGIES = ("height", "area")
BIN_TOLERANCE_M = 0.004  # a region whose median point lies this close to the bin's floor or walls is the bin
FLOOR_TILT_DEG = 15.0  # a region facing up within this ...
FLOOR_SHARE = 0.3  # ... with this share of its points on the floor is the floor
FLOOR_DEPTH_SHARE = 0.5  # ... and so is one where stereo gives depth to fewer than this share of its pixels
FLOOR_HEIGHT_M = 0.01  # a level region lower than this (or half the part's smallest extent) may be the floor
FLOOR_SPREAD_M = 0.02  # ... or whose heights scatter more than this (interquartile): a face is flat
BROTHERS = 3  # the regions nearest the target (within the part's diameter) offered as its brothers
REGION_POINTS = 1500  # region points used by the fit (evenly subsampled)
MODEL_POINTS = 4000  # CAD surface samples for the fit
AMBIGUOUS_PENALTY = 0.5  # without verification, an ambiguous class halves the confidence
CONSUME_SCORE = 0.3  # a detection this well verified takes the regions it explains off the targets
MIN_SCORE = 0.05  # a verified pose scored lower is no detection: the region is reported unread
SAME_PLACE = 0.2  # of the diameter: two poses this near (origins and MSSD) put the part in the same place


@dataclass(frozen=True, eq=False)
class Detection:
    """One recognised part.

    Attributes
    ----------
    part : str
    T_cam_obj : (4, 4) float64
        Object frame to camera 0's frame, metres.
    score : float
        Confidence in [0, 1]: :func:`confidence` of the verification's score and its runner-up
        (without verification, the share of the region's points the pose explains).
    region : int
        The target region's label.
    attitude : int
        The shape group its pose shows the camera (:func:`shown_attitude`), after the
        verification: a representative attitude, or a group that has none (nothing
        detectable seen from there).
    ambiguous : bool
        The tree could not separate its attitude from others (the class was chosen by the
        edges without a decisive margin), and the verification kept that attitude.
    trace : list of dict
        Why: each step with its rule and values.
    regions : tuple of int
        The regions the detection explains (the target and the others its pose predicts).
    tree_attitude : int
        The attitude the tree's classification gave, before the verification (-1: same as
        ``attitude``).
    check_score : float
        The verification's score of the pose (the depth check times the edge support), which
        the thresholds (``min_score``, :data:`CONSUME_SCORE`) and the merging compare (-1: same
        as ``score``).
    """

    part: str
    T_cam_obj: np.ndarray
    score: float
    region: int
    attitude: int
    ambiguous: bool
    trace: list
    regions: tuple = ()
    tree_attitude: int = -1
    check_score: float = -1.0

    @property
    def checked(self):
        """The verification's score (:attr:`check_score`, or :attr:`score` without one)."""
        return self.score if self.check_score < 0 else self.check_score

    def to_dict(self, T_world_cam=None):
        d = {"part": self.part, "T_cam_obj": self.T_cam_obj.tolist(), "score": self.score, "region": self.region,
             "attitude": self.attitude, "attitude_name": f"S{self.attitude + 1}", "ambiguous": self.ambiguous,
             "tree_attitude": self.attitude if self.tree_attitude < 0 else self.tree_attitude,
             "check_score": self.checked, "regions": list(self.regions), "trace": self.trace}
        if T_world_cam is not None:
            d["T_world_obj"] = (np.asarray(T_world_cam) @ self.T_cam_obj).tolist()
        return d


REJECTION_KINDS = ("unread", "merged", "small", "explained")


@dataclass(frozen=True, eq=False)
class Rejection:
    """A target region that was not read, and why. ``kind`` (:data:`REJECTION_KINDS`):
    ``unread``, read and refused (its features or depth cannot be measured, no work region
    fits, or no pose the maps support); ``merged``, read, but its pose was that of a better
    detection; ``small``, too small to be a target; ``explained``, its pixels already
    explained by another region's detection (never read)."""

    region: int
    reason: str
    trace: list = field(default_factory=list)
    kind: str = "unread"

    def to_dict(self):
        return {"region": self.region, "reason": self.reason, "kind": self.kind, "trace": self.trace}


@dataclass(frozen=True, eq=False)
class Recognition:
    """What :func:`recognize` found in one scene.

    Attributes
    ----------
    detections : tuple of Detection
        Most confident first (:attr:`Detection.score`), one per part found.
    rejections : tuple of Rejection
        Regions not read (and detections merged into a better one).
    bin_regions : tuple of int
        Regions set aside as the bin.
    obstacles : dict of int -> list of dict
        Per detection (its index), the world model's prisms (:func:`vision.world_model.obstacles`).
    seconds : float
    """

    detections: tuple
    rejections: tuple
    bin_regions: tuple
    obstacles: dict
    seconds: float


class SceneRegions:
    """The regions of one scene's maps (camera 0), each measured once: its pixels, its surface
    points and centre, its :class:`vision.interpretation.RegionView` (a region is met again as
    the brother and the neighbour of other targets)."""

    def __init__(self, maps, camera):
        self.maps, self.camera, self.K = maps, camera, camera.K
        flat = np.asarray(maps.labels).ravel()
        order = np.argsort(flat, kind="stable")  # each label's pixels in row-major order
        labels, starts = np.unique(flat[order], return_index=True)
        ends = np.append(starts[1:], len(flat))
        self._pixels = {int(k): order[a:b] for k, a, b in zip(labels, starts, ends)}
        self.with_depth = np.isfinite(np.asarray(maps.depth)).ravel()
        self._centres, self._views = {}, {}

    def pixels(self, label):
        """Flat indices of the region's pixels, ascending."""
        return self._pixels.get(int(label), np.zeros(0, dtype=np.int64))

    def depth_pixels(self, label):
        """Flat indices of the region's pixels that have a depth, ascending."""
        p = self.pixels(label)
        return p[self.with_depth[p]]

    def points(self, label, *, limit=None):
        """As :func:`vision.interpretation.region_points` of the region."""
        v, u = np.divmod(self.depth_pixels(label), np.shape(self.maps.labels)[1])
        return pixel_points(v, u, self.maps.depth, self.K, limit=limit)

    def centre(self, label):
        """As :func:`vision.interpretation.surface_centre` of the region."""
        if label not in self._centres:
            p = self.points(label)
            self._centres[label] = p.mean(axis=0) if len(p) else np.full(3, np.nan)
        return self._centres[label]

    def view(self, label):
        """The region's :class:`vision.interpretation.RegionView`; InputError when it cannot be measured."""
        if label not in self._views:
            try:
                self._views[label] = region_view(self.maps.labels, label, self.maps.needles[0].normals,
                                                 self.maps.depth, self.K)
            except InputError as e:
                self._views[label] = e
        if isinstance(self._views[label], InputError):
            raise self._views[label]
        return self._views[label]


class Model:
    """What recognition needs of a tree and its part: the work regions of every attitude, the
    attitudes of every class, and the part's surface samples for the fit."""

    def __init__(self, tree, part):
        from tree.dome import dodecahedral_dome

        if part.mesh_hash != tree.part.get("mesh_sha256"):
            raise InputError(f"tree: compiled for part {tree.part.get('name')!r} "
                             f"(mesh {str(tree.part.get('mesh_sha256'))[:12]}), not {part.name!r} "
                             f"(mesh {part.mesh_hash[:12]}); compile it for this part")
        self.tree, self.part = tree, part
        self.regions = {a.group: WorkRegion.all_of(a.work_model) for a in tree.attitudes}
        self.members = {}
        for g in tree.groups:
            if g.get("class") is not None and g["index"] in self.regions:
                self.members.setdefault(int(g["class"]), []).append(int(g["index"]))
        self.egi = dodecahedral_dome().centres
        self.span = float(np.linalg.norm(part.mesh.extents))  # bounding-box diagonal: the reach to neighbours
        self.points, self.normals = surface_samples(part.mesh, MODEL_POINTS)
        self.dense_points, self.dense_normals = surface_samples(part.mesh, VERIFY_POINTS, seed=1)
        self.symmetries = part.symmetry.rotations()
        # ... continuous ones every third of a sweep step, so that the sweep's turns about a
        # symmetry axis meet them: hypotheses one of them turns into another are repeats
        self.repeats = part.symmetry.rotations(continuous_step_deg=SWEEP_DEG / 3)

    def attitudes_of(self, classes):
        return [a for c in classes for a in self.members.get(c, [])]


def bin_regions(regions, bin_spec, *, part_height=0.02):
    """Labels of the regions that are the bin, from the calibration: the bin's floor is the
    world's z = 0 and its inside the box of ``bin_spec.inner_size`` about the world origin.

    With the median of a region's points (stereo on the bare floor is sparse and noisy, so
    the median), a region is the bin when it lies within :data:`BIN_TOLERANCE_M` of a wall,
    or outside the inside, no higher than the walls' tops (the walls, their tops, the ground
    around); or when it faces up, lies lower than half ``part_height`` (the part's smallest
    extent, or :data:`FLOOR_HEIGHT_M` for a thin part: no face of a part lying on the floor is
    lower) and either lies on the floor,
    has :data:`FLOOR_SHARE` of its points there, has stereo on under
    :data:`FLOOR_DEPTH_SHARE` of its pixels, or has heights that scatter (the bare floor has
    no texture for stereo)."""
    lx, ly, h = bin_spec.inner_size
    T = regions.camera.T_world_cam
    tol = BIN_TOLERANCE_M
    out = []
    for r in regions.maps.regions:
        p = regions.points(r.label, limit=600)
        level = (T[:3, :3] @ r.mean_normal)[2] >= np.cos(np.radians(FLOOR_TILT_DEG))
        if len(p) < 10:
            if level:
                out.append(r.label)  # a level region with next to no stereo: the bare floor
            continue
        w = p @ T[:3, :3].T + T[:3, 3]
        x, y, z = np.median(w, axis=0)
        if z <= h + tol and (abs(abs(x) - lx / 2) <= tol or abs(abs(y) - ly / 2) <= tol
                             or abs(x) > lx / 2 + tol or abs(y) > ly / 2 + tol):
            out.append(r.label)
        elif level and z < max(part_height / 2, FLOOR_HEIGHT_M) and (
                abs(z) <= tol or np.mean(np.abs(w[:, 2]) <= tol) >= FLOOR_SHARE
                or regions.with_depth[regions.pixels(r.label)].mean() < FLOOR_DEPTH_SHARE
                or np.subtract(*np.percentile(w[:, 2], [75, 25])) > FLOOR_SPREAD_M):
            out.append(r.label)
    return out


def targets(regions, candidates, strategy="height"):
    """The region labels of ``candidates`` in the order they are tried: ``height`` (the highest
    mean point above the bin floor first, the paper's "top of the pile") or ``area`` (the
    largest first)."""
    if strategy not in STRATEGIES:
        raise InputError(f"strategy: {strategy!r}; expected one of {', '.join(STRATEGIES)}")
    by_label = {r.label: r for r in regions.maps.regions}
    if strategy == "area":
        return sorted(candidates, key=lambda k: (-by_label[k].area, k))
    T = regions.camera.T_world_cam
    height = {}
    for k in candidates:
        c = regions.centre(k)
        height[k] = float((T[:3, :3] @ c + T[:3, 3])[2]) if np.isfinite(c).all() else -np.inf
    return sorted(candidates, key=lambda k: (-height[k], k))


def classify(model, features, edges, view):
    """``(attitude, ambiguous, trace)``: the representative attitude the tree reads the region as
    (module docstring, step 1)."""
    node, trace = model.tree.root, []
    while node.kind in ("split", "compare"):
        if node.kind == "split":
            x = float(np.asarray(features[node.rule], dtype=np.float64)[node.component])
            child = node.route(features)
            trace.append({"node": "split", "rule": node.rule, "component": node.component, "value": _num(x),
                          "threshold": _num(node.threshold), "went": "below" if x < node.threshold else "above"})
            node = child
            continue
        groups = [model.attitudes_of(c.attitudes) for c in node.children]
        scores = attitude_scores(*edges, view, {a: model.regions[a] for g in groups for a in g}, rule=node.rule)
        k = best_group(scores, groups)
        trace.append({"node": "compare", "rule": node.rule, "scores": {f"S{a + 1}": _num(scores[a]) for a in scores},
                      "went": None if k is None else f"side {k}"})
        if k is None:  # undecided: both sides stay
            return _by_edges(model, node.attitudes, edges, view, trace)
        node = node.children[k]
    if node.kind == "leaf":
        attitudes = model.attitudes_of(node.attitudes)
        trace.append({"node": "leaf", "attitudes": [f"S{a + 1}" for a in attitudes]})
        return attitudes[0], False, trace
    trace.append({"node": "ambiguous", "attitudes": [f"S{a + 1}" for a in model.attitudes_of(node.attitudes)],
                  "reason": node.reason})
    return _by_edges(model, node.attitudes, edges, view, trace)


def _num(x):
    """A float for a trace (plain JSON): None where not finite."""
    x = float(x)
    return x if np.isfinite(x) else None


def _by_edges(model, classes, edges, view, trace):
    """The attitude of ``classes`` whose edges explain the region best (L5), not decisive."""
    attitudes = model.attitudes_of(classes)
    scores = attitude_scores(*edges, view, {a: model.regions[a] for a in attitudes})
    finite = [a for a in attitudes if np.isfinite(scores[a])]
    best = max(finite, key=lambda a: (scores[a], -a)) if finite else attitudes[0]
    trace.append({"node": "guess", "rule": "L5", "scores": {f"S{a + 1}": _num(scores[a]) for a in attitudes},
                  "chose": f"S{best + 1}"})
    return best, True, trace


@dataclass(frozen=True, eq=False)
class Reading:
    """A target region read by the tree, before its pose is verified: what the paper's Fig. 4
    shows (:func:`reading`).

    Attributes
    ----------
    label : int
    brothers : list of int
        The regions offered as its brothers.
    view : vision.interpretation.RegionView
    attitude : int
        The representative attitude the tree's classification gave.
    ambiguous : bool
    trace : list of dict
    candidates : list of vision.interpretation.Interpretation
    chosen : int
        The candidate the attitude's choice (A1-A7, the brothers) took.
    how : dict
        The supports the choice measured.
    """

    label: int
    brothers: list
    view: object
    attitude: int
    ambiguous: bool
    trace: list
    candidates: list
    chosen: int
    how: dict


def reading(model, regions, label, brothers):
    """:class:`Reading` of region ``label`` of ``regions`` (:class:`SceneRegions`) with its
    ``brothers``, or the :class:`Rejection` saying why it cannot be read: the classification
    down the tree, then the direction and the rotation (steps 1-2 of the module docstring)."""
    maps = regions.maps
    normals = maps.needles[0].normals
    region = regions.pixels(label)
    if not regions.with_depth[region].any():
        return Rejection(label, "no depth on the region: its size and position are unknown")
    by_label = {r.label: r for r in maps.regions}
    edges = (maps.edges.edges, maps.edges.direction)
    try:
        features = region_description(maps.labels, [by_label[label]] + [by_label[b] for b in brothers], label,
                                      normals, maps.depth, regions.K, model.egi)
        view = regions.view(label)
    except InputError as e:
        return Rejection(label, f"its features cannot be measured ({e})")
    attitude, ambiguous, trace = classify(model, features, edges, view)
    work = model.regions[attitude]
    candidates = interpretations(view, work)
    if not candidates:
        return Rejection(label, f"read as S{attitude + 1}, but no work region of it gives an attitude for this "
                                "region (its axis along its normal)", trace)
    brother_views = []
    for b in brothers:  # a brother that cannot be measured (seen edge-on) is left out
        try:
            brother_views.append(regions.view(b))
        except InputError:
            continue
    way = model.tree.attitude(attitude).determination.get("choice")
    k, how = determine(way, candidates, edges, view, brother_views, work)
    c = candidates[k]
    trace.append({"step": "determination", "candidates": len(candidates), "way": way or "A1+A4+A3",
                  "chosen": k, "work_region": c.region.index, "rule": c.rule, **how})
    return Reading(int(label), list(brothers), view, int(attitude), bool(ambiguous), trace, candidates, int(k), how)


def read_region(model, regions, label, brothers, *, workers=None, mode="sweep", min_score=MIN_SCORE):
    """:class:`Detection` or :class:`Rejection` of one target region of ``regions``
    (:class:`SceneRegions`; module docstring); ``workers``: a :class:`vision.workers.Workers`
    holding the scene's :class:`vision.depth_check.DepthCheck` (None: no verification);
    ``min_score``: a verified pose scored lower is rejected (not applied without verification)."""
    r = reading(model, regions, label, brothers)
    if isinstance(r, Rejection):
        return r
    attitude, ambiguous, trace, view = r.attitude, r.ambiguous, r.trace, r.view
    T = pose(r.candidates[r.chosen], view)
    points = regions.points(label, limit=REGION_POINTS)
    if mode == "none" or workers is None:
        T, fit = refine(T, points, model.points, model.normals)
        trace.append({"step": "refinement", **fit})
        score = explained(T, points, model.points, model.normals) * (AMBIGUOUS_PENALTY if ambiguous else 1.0)
        return Detection(model.part.name, T, float(score), int(label), shown_attitude(model, T), bool(ambiguous),
                         trace, (int(label),), int(attitude))
    T, _, v, info = verify(model, workers, view, regions.pixels(label), T, attitude, mode=mode, points=points)
    final = shown_attitude(model, T)
    trace.append({"step": "verification", **info, "attitude": f"S{final + 1}"})
    if v["score"] < min_score:
        return Rejection(label, f"no pose the maps support: the best of {info['hypotheses']} hypotheses scored "
                                f"{v['score']:.3f}, under the {min_score:g} a detection needs", trace)
    maps = regions.maps
    explained_labels = np.unique(maps.labels.ravel()[v["agreeing_pixels"]])
    seen = [(int(b), regions.depth_pixels(b)) for b in explained_labels
            if b > 0 and b != label]
    ours = [b for b, p in seen if len(p) and np.isin(p, v["agreeing_pixels"]).mean() >= 0.5]
    same = model.tree.attitude_key(final) == model.tree.attitude_key(attitude)  # twins are one attitude
    return Detection(model.part.name, T, confidence(v["score"], info["runner_up"]), int(label), int(final),
                     bool(ambiguous and same), trace, (int(label),) + tuple(ours), int(attitude), float(v["score"]))


def confidence(score, runner_up):
    """``float``: a verified detection's confidence, the mean of its verification ``score`` and
    that score's margin over ``runner_up`` (:func:`vision.verify.runner_up`, the best score of a
    refined answer that puts the part elsewhere): ``score - runner_up / 2``, from ``score / 2``
    (two readings explain the region equally) to ``score`` (no other reading). Measured in
    DEVELOPERS: it orders detections by correctness better than the score alone."""
    return float(score - min(runner_up, score) / 2)


def shown_attitude(model, T_cam_obj):
    """The shape group (index) the part at ``T_cam_obj`` shows the camera: the attitude a
    detection reports, the one its pose is in (a hypothesis from one attitude's work region
    can be fitted into a neighbouring one)."""
    seen = model.tree.groups_seen(T_cam_obj[:3, :3], T_cam_obj[:3, 3])
    if len(seen) != 1:
        raise InputError(f"tree: {len(seen)} shape groups hold the viewer direction of a pose; expected every dome "
                         "direction in one group (a malformed tree file)")
    return int(next(iter(seen)))


def brothers_of(regions, label, candidates, diameter, *, count=BROTHERS):
    """The regions of ``candidates`` (labels of ``regions``, :class:`SceneRegions`) nearest
    region ``label`` in 3-D, within ``diameter`` metres of its surface centre: the regions that
    may be the same part's."""
    c = regions.centre(label)
    if not np.isfinite(c).all():
        return []
    near = []
    for k in candidates:
        if k == label:
            continue
        ck = regions.centre(k)
        if np.isfinite(ck).all() and np.linalg.norm(ck - c) <= diameter:
            near.append((float(np.linalg.norm(ck - c)), k))
    return [k for _, k in sorted(near)[:count]]


def same_place(T_a, T_b, diameter, vertices, symmetries, *, reach=SAME_PLACE):
    """Two poses (4 x 4, one frame) that put a part in nearly the same place: their origins, and
    the MSSD between them through the part's ``symmetries`` (``vertices``: its mesh's), both
    under ``reach`` of its ``diameter``."""
    from sim.metrics import mssd

    return bool(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]) < reach * diameter
                and mssd(T_a[:3, :3], T_a[:3, 3], T_b[:3, :3], T_b[:3, 3], vertices, symmetries) < reach * diameter)


def suppress(detections, diameter, vertices, symmetries, *, reach=SAME_PLACE):
    """``(kept, merged)``: ``detections`` by descending verification score
    (:attr:`Detection.checked`), each dropped when a better one puts the part in nearly the
    same place (:func:`same_place`: two regions of one part, read alike); two parts side by
    side stay two."""
    kept, merged = [], []
    for d in sorted(detections, key=lambda d: (-d.checked, d.region)):
        near = [k for k in kept if same_place(d.T_cam_obj, k.T_cam_obj, diameter, vertices, symmetries, reach=reach)]
        if near:
            merged.append((d, near[0]))
        else:
            kept.append(d)
    return kept, merged


def candidate_regions(regions, tree, part, bin_spec):
    """``(candidates, rejected, on_bin)`` of ``regions`` (:class:`SceneRegions`): the labels
    of the regions that may be read (off the bin, large enough for ``tree``'s sensor), the
    :class:`Rejection` of those too small, and the labels of the bin's regions."""
    maps = regions.maps
    on_bin = bin_regions(regions, bin_spec, part_height=float(np.min(part.mesh.extents)))
    least = tree.sensor.min_face_pixels
    rejected = [Rejection(r.label, f"{r.area} pixels, under the {least} a detectable face needs", kind="small")
                for r in maps.regions if r.label not in on_bin and r.area < least]
    return [r.label for r in maps.regions if r.label not in on_bin and r.area >= least], rejected, on_bin


def recognize(maps, camera, tree, part, bin_spec, *, strategy="height", limit=None, verify_mode="sweep",
              workers=None, min_score=MIN_SCORE):
    """:class:`Recognition` of one scene's maps (camera 0) with ``tree`` (tree.tree_file.Tree)
    for ``part`` (scenes.part.Part); ``bin_spec`` (scenes.recipe.BinSpec) places the bin;
    ``limit`` caps the target regions tried (default: all); ``verify_mode`` (one of
    :data:`VERIFY_MODES`) what the verification chooses among (``none``: the tree's answer,
    refined); ``workers``: the processes that verify (default: one per core,
    :mod:`vision.workers`; the answers do not depend on it); ``min_score``: verified poses
    scored lower are reported as rejections (0: every region read gives a detection)."""
    if verify_mode not in VERIFY_MODES:
        raise InputError(f"verify: {verify_mode!r}; expected one of {', '.join(VERIFY_MODES)}")
    if isinstance(min_score, bool) or not isinstance(min_score, (int, float)) or not 0.0 <= min_score <= 1.0:
        raise InputError(f"min_score: {min_score!r}; expected a verification score from 0 to 1")
    workers = processes(workers)
    t0 = time.perf_counter()
    model = Model(tree, part)
    regions = SceneRegions(maps, camera)
    candidates, rejected, on_bin = candidate_regions(regions, tree, part, bin_spec)
    order = targets(regions, candidates, strategy)
    if limit is not None:
        order = order[:int(limit)]
    found, consumed = [], {}
    with Workers(DepthCheck(model, maps, camera), 1 if verify_mode == "none" else workers) as pool:
        for label in order:
            if label in consumed:
                rejected.append(Rejection(label, f"explained by region {consumed[label]}'s detection (the same part)",
                                          kind="explained"))
                continue
            out = read_region(model, regions, label, brothers_of(regions, label, candidates, model.span),
                              workers=pool, mode=verify_mode, min_score=min_score)
            (found if isinstance(out, Detection) else rejected).append(out)
            if isinstance(out, Detection) and out.checked >= CONSUME_SCORE:
                for b in out.regions[1:]:
                    consumed.setdefault(b, label)
    kept, merged = suppress(found, model.span, np.asarray(part.mesh.vertices), model.symmetries)
    kept.sort(key=lambda d: (-d.score, d.region))
    rejected += [Rejection(d.region, f"the same part as region {better.region}'s detection, which scored higher "
                                     f"({better.checked:.2f} against {d.checked:.2f})", d.trace, kind="merged")
                 for d, better in merged]
    world = {i: obstacles(d, regions, candidates, model.span, surface=(model.points, model.normals))
             for i, d in enumerate(kept)}
    return Recognition(tuple(kept), tuple(rejected), tuple(on_bin), world, time.perf_counter() - t0)
