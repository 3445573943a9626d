"""Compiling the interpretation tree of a part for a sensor, with no person in the loop.

Steps (the paper's "Deriving the interpretation tree"):

1. apparent shapes from the 60 dome directions (:mod:`tree.apparent`, labels by majority over
   three rotations about the view), shape groups and representative attitudes
   (:mod:`tree.groups`);
2. each attitude's range: the directions of the once-subdivided dome (240) whose apparent
   shape has the group's label, with its 60-dome members;
3. observations: ``samples`` noisy synthetic maps per attitude (half to set the rules'
   thresholds, half to check them), from directions of its range
   in turn, each at a random rotation about the view (the lights turn with the viewer, so the
   rotation changes what is lit) and with the bench's noise (:mod:`tree.observe`); the work
   model is the noise-free observation at the representative attitude;
4. the classification part, by measured rule adoption (:mod:`tree.rules`), over classes of
   attitudes: attitudes the part's symmetries map onto each other look the same and are one
   class (:func:`tree.groups.symmetric_twins`), named by its largest;
5. per attitude, the determination of direction and rotation (A1: the EGI mass centre; A4: the
   face shape's best circular shift against the work model's,
   :func:`vision.attitude.attitude_from_region`), its error measured on the observations up
   to the part's symmetries, also up to a half turn about the face's normal. The end of the axis is
   chosen by the area's skew along it (A3); a work model whose region is symmetric about its
   centre (skew and half-turned ``d(theta)`` alike) is marked ``half_turn_open``: from that
   region alone the rotation is known up to a half turn, which the edge rules (A6, A7, not
   built yet) would settle. ``half_turn_settled`` says whether at most a quarter of the
   observations came out a half turn off.

Random numbers come from ``numpy.random.default_rng([seed, attitude, sample])``: the same part,
sensor and settings give the same tree, byte for byte.
"""

import logging
import time

import numpy as np

from scenes.errors import InputError
from scenes.transforms import axis_angle_matrix
from tree.apparent import Viewer, apparent_shapes
from tree.dome import dodecahedral_dome, viewer_frame
from tree.groups import shape_groups, symmetric_twins
from tree.observe import Noise, observe
from tree.rules import build_classification
from tree.tree_file import Attitude, Tree
from vision.attitude import attitude_from_region, lift_axis, roll, rotation_angle_deg, shape_rotation
from vision.features import axis_skew, image_angle, plane_angle

log = logging.getLogger(__name__)

COMPILER_VERSION = 11  # bump when a change to the compiler changes its trees
SKEW_MIN = 0.1  # a work model's skewness below this says nothing about the axis's ends


def compile_tree(part, sensor, *, samples=24, seed=0, noise=Noise(), min_margin=0.05, range_subdivisions=1,
                 progress=None):
    """Compile the :class:`tree.tree_file.Tree` of ``part`` (scenes.part.Part) for ``sensor``
    (tree.apparent.Sensor); ``progress`` (callable(str)) hears of each step."""
    if not isinstance(samples, int) or not 2 <= samples <= 200:
        raise InputError(f"samples: {samples!r}; expected 2 to 200 observations per attitude")
    if range_subdivisions not in (0, 1, 2):
        raise InputError(f"range_subdivisions: {range_subdivisions!r}; expected 0, 1 or 2")
    say = progress or (lambda text: None)
    t0 = time.perf_counter()
    viewer = Viewer(part, sensor)
    dome, fine = dodecahedral_dome(), dodecahedral_dome(range_subdivisions)
    say("apparent shapes from the 60 dome directions")
    shapes = apparent_shapes(part, sensor, dome.centres, viewer=viewer)
    groups = shape_groups(part, shapes, viewer)
    twin_of = symmetric_twins(groups, dome, part.symmetry)
    reps = [g for g in groups if g.representative is not None]
    if not reps:
        raise InputError(f"part {part.name!r}: no usable attitude under this sensor (every shape group is "
                         f"{'; '.join(sorted({g.reason for g in groups}))}); expected a part with a detectable face")
    say(f"the attitudes' ranges on the {len(fine.centres)}-direction dome")
    fine_labels = ([s.label for s in shapes] if range_subdivisions == 0 else
                   [s.label for s in apparent_shapes(part, sensor, fine.centres, viewer=viewer)])
    samples_by, models, counts, determination = {}, {}, {}, {}
    for g in reps:
        say(f"observations of S{g.index + 1}")
        rng_dirs = [dome.centres[m] for m in g.members]
        if range_subdivisions:
            rng_dirs += [fine.centres[k] for k, lab in enumerate(fine_labels) if np.array_equal(lab, g.label)]
        order = np.random.default_rng([seed, g.index]).permutation(len(rng_dirs))  # draw from the whole range
        rng_dirs = [rng_dirs[k] for k in order]
        rep_view = viewer.view(-g.R_cam_obj[2], R_cam_obj=g.R_cam_obj)
        model = observe(rep_view, dome.centres)
        if model is None:
            continue
        obs, truths = [], []
        rngs = [np.random.default_rng([seed, g.index, i]) for i in range(samples)]
        Rs = [roll(rng.uniform(0, 2 * np.pi)) @ viewer_frame(rng_dirs[i % len(rng_dirs)]) for i, rng in enumerate(rngs)]
        for R, rng, view in zip(Rs, rngs, viewer.views(Rs)):
            o = observe(view, dome.centres, noise=noise, rng=rng)
            if o is not None:
                obs.append(o)
                truths.append(R)
        if not obs:
            continue
        samples_by[g.index] = [o.features for o in obs]
        models[g.index] = (model, rep_view.R_cam_obj)
        counts[g.index] = len(obs)
        determination[g.index] = _determination(model, rep_view.R_cam_obj, obs, truths, part.symmetry)
    if not samples_by:
        raise InputError(f"part {part.name!r}: no representative attitude left a region to observe; expected "
                         "a part the sensor can see")
    say("rule adoption")
    # symmetric twins are one class, named by its largest member that was observed
    class_of = {a: min(b for b in samples_by if twin_of[b] == twin_of[a]) for a in samples_by}
    classes = {}
    for a, obs in samples_by.items():
        classes.setdefault(class_of[a], []).extend(obs)
    root = build_classification(classes, min_margin=min_margin)
    attitudes = []
    for g in reps:
        if g.index not in samples_by:
            continue
        model, R = models[g.index]
        t = model.target
        regions = {}
        for k, p in enumerate(model.parts):  # what the direction and rotation rules need of each region
            regions.update({f"region{k}_inertia": p.inertia, f"region{k}_normal": R.T @ p.mean_normal,
                            f"region{k}_axis": R.T @ lift_axis(p.axis, p.mean_normal),
                            f"region{k}_plane_angle": np.array([plane_angle(p.axis, p.mean_normal)]),
                            f"region{k}_shape": p.shape, f"region{k}_coverage": np.array([p.coverage]),
                            f"region{k}_skew": np.array([p.skew])})
        attitudes.append(Attitude(g.index, np.asarray(-R[2]), np.asarray(R), g.sectional_area,
                                  R.T @ t.mean_normal, R.T @ lift_axis(t.axis, t.mean_normal),
                                  {**model.features, **regions}, counts[g.index], determination[g.index]))
    group_rows = [{"index": g.index, "label": np.flatnonzero(g.label).tolist(), "members": g.members.tolist(),
                   "representative": g.representative if g.index in samples_by else None,
                   "reason": g.reason or ("" if g.index in samples_by else
                                          "no region left to observe at its attitude (noise-free or noisy)"),
                   "sectional_area_m2": g.sectional_area, "class": class_of.get(g.index)}
                  for g in groups]
    adopted = sorted({n.rule for n in root.nodes() if n.kind == "split"})
    stats = {"shape_groups": len(groups), "attitudes": len(attitudes), "depth": root.depth(),
             "rules_adopted": adopted, "ambiguous": [list(n.attitudes) for n in root.nodes() if n.kind == "ambiguous"],
             "classes": len(classes),
             "twins": [sorted(a for a in samples_by if class_of[a] == c) for c in sorted(classes)
                       if sum(1 for a in samples_by if class_of[a] == c) > 1]}
    log.info("compiled %s in %.1f s: %s", part.name, time.perf_counter() - t0, stats)
    return Tree({"name": part.name, "mesh_sha256": part.mesh_hash, "faces": len(part.faces)}, sensor,
                noise.to_dict(), {"samples": samples, "seed": seed, "min_margin": min_margin,
                                  "range_subdivisions": range_subdivisions, "compiler": COMPILER_VERSION},
                tuple(group_rows), tuple(attitudes), root, stats)


def determine_axis(observed, model, alpha):
    """Radians in the image: where the work model region ``model``'s axis (at ``alpha`` from its
    image x, in its face plane) lies in the ``observed`` region (both
    :class:`tree.observe.RegionView`).

    A4: the circular shift that turns the model's ``d(theta)`` onto the observed one, when both
    curves hold a boundary point in at least 90% of their bins; otherwise (a face not
    star-shaped about its mass centre, whose filled-in bins differ between views) the observed
    canonical axis. A3: the end of the axis where the area leans the same way as the model's,
    when both skews are clear of ``SKEW_MIN`` (a symmetric outline leaves the shift a half turn
    open).
    """
    if observed.coverage >= 0.9 and model.coverage >= 0.9:
        axis = image_angle(alpha + shape_rotation(observed.shape, model.shape), observed.mean_normal)
    else:
        axis = observed.axis
    if abs(model.skew) > SKEW_MIN:
        skew = axis_skew(observed.mask, observed.mean_normal, axis)
        if abs(skew) > SKEW_MIN and np.sign(skew) != np.sign(model.skew):
            axis += np.pi
    return float(axis)


def _determination(model, R_rep, obs, truths, symmetry):
    """The A1 + A4 + A3 attitude error over the observations, degrees, up to the part's
    symmetries (and up to a half turn about the target face's normal: the ambiguity a region
    symmetric about its centre leaves)."""
    rotations = symmetry.rotations()
    # the work model's regions: each one's directions in the object frame, its axis in its plane
    refs = [(part, R_rep.T @ part.mean_normal, R_rep.T @ lift_axis(part.axis, part.mean_normal),
             plane_angle(part.axis, part.mean_normal)) for part in model.parts]
    errors = []
    for o, R in zip(obs, truths):
        t = o.target
        # which of the model's regions the target is: the nearest original face inertia
        part, n_obj, a_obj, alpha = min(refs, key=lambda r: abs(t.inertia[0] - r[0].inertia[0]) / r[0].inertia[0]
                                        + abs(t.inertia[1] - r[0].inertia[1]))
        try:
            axis = determine_axis(t, part, alpha)
            est = attitude_from_region(t.mean_normal, axis, n_obj, a_obj)
        except InputError:
            continue
        turned = est @ axis_angle_matrix(n_obj, np.pi)  # the same face, half a turn about its normal
        errors.append((min(rotation_angle_deg(est, R @ S) for S in rotations),
                       min(rotation_angle_deg(x, R @ S) for S in rotations for x in (est, turned))))
    e = np.array([x for x, _ in errors])
    e_half = np.array([y for _, y in errors])
    target = model.target
    d = np.asarray(target.shape)
    symmetric = bool(abs(target.skew) <= SKEW_MIN
                     and np.linalg.norm(np.roll(d, len(d) // 2) - d) <= 0.1 * np.linalg.norm(d))
    out = {"rules": ["A1", "A4", "A3"], "model_regions": len(refs), "model_skew": target.skew,
           "half_turn_open": symmetric, "observations": int(len(e))}
    if not len(e):
        return {**out, "error_deg_median": None, "error_deg_p90": None, "error_deg_median_up_to_half_turn": None,
                "half_turns": 0, "half_turn_settled": False}
    half_turns = int(np.sum(e > 150.0))
    return {**out, "error_deg_median": float(np.median(e)), "error_deg_p90": float(np.percentile(e, 90)),
            "error_deg_median_up_to_half_turn": float(np.median(e_half)), "half_turns": half_turns,
            "half_turn_settled": half_turns * 4 <= len(e)}


def cache_key(part, sensor, *, samples=24, seed=0, noise=Noise(), min_margin=0.05, range_subdivisions=1):
    """``str``: hex digest naming a compilation (part mesh, sensor, settings, compiler version)."""
    import hashlib
    import json

    from tree.tree_file import SCHEMA

    blob = json.dumps({"schema": SCHEMA, "compiler": COMPILER_VERSION, "mesh": part.mesh_hash,
                       "sensor": sensor.to_dict(), "noise": noise.to_dict(), "samples": samples, "seed": seed,
                       "min_margin": min_margin, "range_subdivisions": range_subdivisions}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def cached_tree(part, sensor, *, cache=True, progress=None, **settings):
    """``(tree, from_cache)``: :func:`compile_tree`, kept in the cache folder by
    :func:`cache_key` (a damaged cache file is compiled again and replaced)."""
    from scenes.files import cache_dir
    from tree.tree_file import load_tree, save_tree

    path = cache_dir() / "trees" / f"{part.name}-{cache_key(part, sensor, **settings)[:20]}.json"
    if cache and path.exists():
        try:
            tree = load_tree(path)
            tree.check(part, sensor)
            return tree, True
        except InputError as e:
            log.warning("cached tree %s unusable (%s); compiling again", path, e)
    tree = compile_tree(part, sensor, progress=progress, **settings)
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        save_tree(tree, path)
    return tree, False
