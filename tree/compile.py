"""Compiling the interpretation tree of a part for a sensor, with no person in the loop.

Steps (the paper's "Deriving the interpretation tree"):

1. apparent shapes from the 60 dome directions (:mod:`tree.apparent`, labels by majority over
   three rotations about the view), shape groups and representative attitudes
   (:mod:`tree.groups`);
2. each attitude's range: the directions of the once-subdivided dome (240) whose apparent
   shape has the group's label, with its 60-dome members;
3. observations: ``samples`` noisy synthetic maps per attitude (half to set the rules'
   thresholds, half to check them), from directions of its range
   in turn, each tilted at random by up to ``JITTER_DEG`` and at a random rotation about the
   view (the lights turn with the viewer, so the rotation changes what is lit), with the
   bench's noise (:mod:`tree.observe`); the work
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
   region alone the rotation is known up to a half turn;
6. the edge work models (:mod:`tree.edge_models`: the edges around each work-model region
   that a half turn does not map onto edges, from every direction of the range) and the
   choice among the other candidates (the other end, the next shifts, alike regions, A7's
   turns of a cylindrical region): by the edges (A6), by the brother regions' positions (A3),
   or both, whichever is measured to do best (:mod:`tree.edge_rules`).
   ``half_turn_settled`` says whether at most a quarter of the observations came out a half
   turn off, with the rules adopted;
7. L5, then L7, on the sets the threshold rules leave ambiguous (:func:`tree.edge_rules.adopt_l5`).

Random numbers come from ``numpy.random.default_rng([seed, attitude, sample])``: the same part,
sensor and settings give the same tree, byte for byte.
"""

import logging
import time

import numpy as np

from scenes.errors import InputError
from tree.apparent import Viewer, apparent_shapes
from tree.dome import dodecahedral_dome, viewer_frame
from tree.groups import shape_groups, symmetric_twins
from tree.observe import Noise, observe
from tree.rules import build_classification
from tree.tree_file import Attitude, Tree
from vision.attitude import lift_axis, roll
from tree.edge_models import edge_models
from tree.edge_rules import adopt_l5, determination_rules
from vision.interpretation import CHOICE_SETTINGS, WorkRegion
from vision.features import plane_angle

log = logging.getLogger(__name__)

COMPILER_VERSION = 19  # bump when a change to the compiler changes its trees
JITTER_DEG = 6.0  # observations: up to this far from a direction of the range (half the 240-dome spacing)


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
    samples_by, models, counts, determination, observed = {}, {}, {}, {}, {}
    for g in reps:
        say(f"observations of S{g.index + 1}")
        rng_dirs = [dome.centres[m] for m in g.members]
        if range_subdivisions:
            rng_dirs += [fine.centres[k] for k, lab in enumerate(fine_labels) if np.array_equal(lab, g.label)]
        order = np.random.default_rng([seed, g.index]).permutation(len(rng_dirs))  # draw from the whole range
        rng_dirs = [rng_dirs[k] for k in order]
        rep_view = viewer.view(-g.R_cam_obj[2], R_cam_obj=g.R_cam_obj)
        model = observe(rep_view, dome.centres, sensor=sensor)
        if model is None:
            continue
        obs, truths = [], []
        rngs = [np.random.default_rng([seed, g.index, i]) for i in range(samples)]
        Rs = [roll(rng.uniform(0, 2 * np.pi)) @ viewer_frame(_jittered(rng_dirs[i % len(rng_dirs)], rng))
              for i, rng in enumerate(rngs)]
        for R, rng, view in zip(Rs, rngs, viewer.views(Rs)):
            o = observe(view, dome.centres, noise=noise, rng=rng, sensor=sensor)
            if o is not None:
                obs.append(o)
                truths.append(R)
        if not obs:
            continue
        samples_by[g.index] = [o.features for o in obs]
        counts[g.index] = len(obs)
        edges = edge_models(viewer, model, rep_view, _distinct([-rep_view.R_cam_obj[2]] + rng_dirs))
        work = work_model(model, rep_view.R_cam_obj, edges, sensor.distance)
        models[g.index] = (model, rep_view.R_cam_obj, work)
        observed[g.index] = (obs, truths)
        determination[g.index] = determination_rules(WorkRegion.all_of(work), model.target, obs, truths,
                                                      part.symmetry)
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
    say("edge rules L5 and L7 for the attitudes no threshold separates")
    root = adopt_l5(root, classes, {c: [a for a in samples_by if class_of[a] == c] for c in classes},
                    {a: WorkRegion.all_of(models[a][2]) for a in samples_by}, observed, min_margin=min_margin)
    attitudes = []
    for g in reps:
        if g.index not in samples_by:
            continue
        model, R, work = models[g.index]
        t = model.target
        attitudes.append(Attitude(g.index, np.asarray(-R[2]), np.asarray(R), g.sectional_area,
                                  R.T @ t.mean_normal, R.T @ lift_axis(t.axis, t.mean_normal), work,
                                  counts[g.index], determination[g.index]))
    group_rows = [{"index": g.index, "label": np.flatnonzero(g.label).tolist(), "members": g.members.tolist(),
                   "representative": g.representative if g.index in samples_by else None,
                   "reason": g.reason or ("" if g.index in samples_by else
                                          "no region left to observe at its attitude (noise-free or noisy)"),
                   "sectional_area_m2": g.sectional_area, "class": class_of.get(g.index)}
                  for g in groups]
    adopted = sorted({n.rule for n in root.nodes() if n.kind in ("split", "compare")})
    stats = {"shape_groups": len(groups), "attitudes": len(attitudes), "depth": root.depth(),
             "rules_adopted": adopted, "ambiguous": [list(n.attitudes) for n in root.nodes() if n.kind == "ambiguous"],
             "classes": len(classes),
             "twins": [sorted(a for a in samples_by if class_of[a] == c) for c in sorted(classes)
                       if sum(1 for a in samples_by if class_of[a] == c) > 1]}
    log.info("compiled %s in %.1f s: %s", part.name, time.perf_counter() - t0, stats)
    return Tree({"name": part.name, "mesh_sha256": part.mesh_hash, "faces": len(part.faces)}, sensor,
                noise.to_dict(), {"samples": samples, "seed": seed, "min_margin": min_margin,
                                  "range_subdivisions": range_subdivisions, "compiler": COMPILER_VERSION,
                                  "choice": CHOICE_SETTINGS},
                tuple(group_rows), tuple(attitudes), root, stats)


def _jittered(direction, rng, *, degrees=JITTER_DEG):
    """``direction`` tilted by up to ``degrees`` (uniform over that disc of directions), so that
    observations do not sit exactly on the directions the work models were made from."""
    d = np.asarray(direction, dtype=np.float64)
    R = viewer_frame(d)
    r = np.radians(degrees) * np.sqrt(rng.uniform())
    phi = rng.uniform(0, 2 * np.pi)
    out = np.cos(r) * d + np.sin(r) * (np.cos(phi) * R[0] + np.sin(phi) * R[1])
    return out / np.linalg.norm(out)


def _distinct(directions, *, cos=0.9999):
    """The unit directions of ``directions``, each once, in order."""
    out = []
    for d in directions:
        d = np.asarray(d, dtype=np.float64) / np.linalg.norm(d)
        if not any(d @ x > cos for x in out):
            out.append(d)
    return np.array(out)


def work_model(model, R_rep, edges, distance):
    """``dict`` of str -> array: the work model of a representative attitude, as the tree file
    stores it: the target's features (L1..L6) and, per region of the noise-free observation
    ``model`` at R_cam_obj ``R_rep``, what the direction and rotation rules need
    (:meth:`vision.interpretation.WorkRegion.from_work_model` reads it back), with its edge
    models ``edges``; the camera is ``distance`` metres from the part's mass centre."""
    camera_obj = -distance * np.asarray(R_rep)[2]  # the camera's centre in the object frame
    regions = {}
    for k, p in enumerate(model.parts):
        regions.update({f"region{k}_inertia": p.inertia, f"region{k}_normal": R_rep.T @ p.mean_normal,
                        f"region{k}_axis": R_rep.T @ lift_axis(p.axis, p.mean_normal),
                        f"region{k}_plane_angle": np.array([plane_angle(p.axis, p.mean_normal)]),
                        f"region{k}_shape": p.shape, f"region{k}_coverage": np.array([p.coverage]),
                        f"region{k}_skew": np.array([p.skew]), f"region{k}_centre": R_rep.T @ p.centre + camera_obj,
                        f"region{k}_surface": p.surface,
                        f"region{k}_needles": np.round(p.needles @ R_rep, 4).ravel(),  # object frame
                        f"region{k}_class_centres": np.nan_to_num(p.class_centres @ R_rep + camera_obj).ravel(),
                        f"region{k}_class_present": np.isfinite(p.class_centres).all(axis=1).astype(np.float64),
                        **dict(zip((f"region{k}_edge_directions", f"region{k}_edge_counts", f"region{k}_edges"),
                                   edges[k].to_arrays()))})
    return {**model.features, **regions}


def cache_key(part, sensor, *, samples=24, seed=0, noise=Noise(), min_margin=0.05, range_subdivisions=1):
    """``str``: hex digest naming a compilation (part mesh, sensor, settings, compiler version)."""
    import hashlib
    import json

    from tree.tree_file import SCHEMA

    import cv2  # the edge maps, and so the edge rules, come from OpenCV's blur and Canny

    blob = json.dumps({"schema": SCHEMA, "compiler": COMPILER_VERSION, "opencv": cv2.__version__,
                       "mesh": part.mesh_hash,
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
