"""Scoring detections against a scene's ground truth, as BOP scores them, with per-stage
diagnostics.

Per part, every estimate is compared with every ground-truth instance of that part seen by
the camera (:mod:`sim.metrics`): MSSD and ADD through the part's symmetries, MSPD, VSD (on
distance images of the part cast alone at each pose; the test image is the scene's exact
ground-truth depth), and ADD-S. Recall follows BOP's matching at each threshold; the targets
are the instances at least ``min_visible`` visible (BOP: 0.1).

- ``AR_MSSD``: thresholds 0.05..0.5 of the part's diameter; ``AR_MSPD``: 5..50 px times the
  image width over 640; ``AR_VSD``: tolerance tau 0.05..0.5 of the diameter, each at
  thresholds 0.05..0.5, delta 15 mm; ``AR`` their mean. ``ADD``/``ADD-S`` recall: error under
  0.1 of the diameter.
- Per detection (``diagnostics``): the instance its region came from (the ground truth's
  majority over the region's pixels), whether the representative attitude was right (the
  shape group of the truth's viewer direction on the dome, through the part's symmetries,
  against the detection's attitude, after the verification and as the tree's classification
  gave it, compared by ``tree.tree_file.Tree.attitude_key``: symmetric twins are one), the
  rotation error (degrees, through the symmetries), the translation
  error (mm) and the MSSD against that instance.
- Per target (``outcomes`` of each visibility level): where each instance was found or lost,
  the first that holds of :data:`OUTCOMES`: ``found`` (a detection from its region is
  correct), ``wrong_pose`` (detections came from its regions, none correct), ``not_read``
  (a region of it was read and refused: its features or depth could not be measured, no
  pose had the maps' support, or its pose was a better detection's), ``outside_regions``
  (under :data:`OUTSIDE_SHARE` of its visible pixels lie in the binary map's regions:
  shadowed, too steep or too dark for the needle map, or in pieces under a region's least
  size) and ``not_tried`` (its pixels are in regions, none of them read as its own: merged
  with a neighbour's region, too small to be a target, explained by another region's
  detection, set aside as the bin, or past the targets asked for). A region counts for the
  instance most of its pixels show, whichever part's tree refused it. A poses file written
  before the region map was kept (2026-12-18) tells neither refused regions nor the region
  map: ``not_read`` and ``outside_regions`` are None there, and those targets count as
  ``not_tried``.

The poses file (``binpick.poses/1``, written by :func:`poses_document`) names the scene by the
SHA-256 of its ``scene.json``, so poses are never scored against another scene.
"""

import hashlib
import json
from pathlib import Path

import numpy as np

from scenes.errors import InputError
from scenes.part import surface_samples
from scenes.transforms import rotation_angle
from sim import metrics

POSES_SCHEMA = "binpick.poses/1"
CONTINUOUS_STEP_DEG = 360.0 / np.ceil(np.pi / 0.01)  # bop_toolkit's max_sym_disc_step 0.01: 315 turns, 1.14 deg
PRUNE = 1.6  # estimate-truth pairs farther apart than this many diameters err past every threshold
ADD_THRESHOLD = metrics.ADD_THRESHOLD
ADD_POINTS = 1000  # surface samples for ADD and ADD-S
OUTCOMES = ("found", "wrong_pose", "not_read", "outside_regions", "not_tried")
OUTSIDE_SHARE = 0.1  # a target with less of its visible pixels in the binary map's regions is outside them
READ_REJECTIONS = ("unread", "merged")  # vision.recognize.Rejection kinds of a region read and refused


def scene_digest(scene_dir):
    """``str``: SHA-256 of a scene folder's ``scene.json`` (which holds every file's checksum)."""
    path = Path(scene_dir) / "scene.json"
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise InputError(f"scene {scene_dir}: scene.json cannot be read ({exc.strerror}); expected a scene "
                         "folder written by binpick scene") from None


def encode_mask(mask):
    """``list`` of ``[start, length]`` runs of a boolean image's True pixels, row-major."""
    m = np.asarray(mask, dtype=bool).ravel()
    d = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return np.stack([starts, ends - starts], axis=1).tolist()


def decode_mask(runs, shape, where="region_pixels"):
    """The boolean image of :func:`encode_mask`'s runs."""
    size = int(np.prod(shape))
    m = np.zeros(size, dtype=bool)
    try:
        for start, length in runs:
            if start != int(start) or length != int(length):
                raise ValueError
            start, length = int(start), int(length)
            if start < 0 or length < 0 or start + length > size:
                raise ValueError
            m[start:start + length] = True
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{where}: not runs [start, length] within a {shape[1]}x{shape[0]} image") from None
    return m.reshape(shape)


def poses_document(recognition, scene_dir, scene, tree, labels, *, strategy):
    """``dict``: the poses file of one scene's :class:`vision.recognize.Recognition` (``labels``:
    the region label image the detections refer to)."""
    cam = scene.cameras[0]
    detections = []
    for i, d in enumerate(recognition.detections):
        row = d.to_dict(cam.T_world_cam)
        row["region_pixels"] = encode_mask(labels == d.region)
        row["obstacles"] = recognition.obstacles.get(i, [])
        detections.append(row)
    rejections = [dict(r.to_dict(), region_pixels=encode_mask(labels == r.region)) for r in recognition.rejections]
    return {"schema": POSES_SCHEMA, "scene": str(scene_dir), "scene_sha256": scene_digest(scene_dir),
            "camera": cam.name, "image_size": [cam.width, cam.height],
            "tree": {"part": tree.part.get("name"), "mesh_sha256": tree.part.get("mesh_sha256"),
                     "compiler": tree.settings.get("compiler")},
            "strategy": strategy, "seconds": recognition.seconds,
            "detections": detections, "rejections": rejections, "bin_regions": list(recognition.bin_regions),
            "region_map": encode_mask(np.asarray(labels) > 0)}


def load_poses(path, scene_dir):
    """The poses file at ``path`` for the scene folder ``scene_dir``, checked: its schema, that
    it was made from this very scene, and every detection's pose."""
    where = f"--poses {path}"
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{where}: no such file; expected a poses file written by binpick recognize") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{where}: cannot be read as JSON ({exc}); expected a poses file written by "
                         "binpick recognize") from None
    if not isinstance(doc, dict) or doc.get("schema") != POSES_SCHEMA:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise InputError(f"{where}: schema {got!r}; expected {POSES_SCHEMA!r}")
    if doc.get("scene_sha256") != scene_digest(scene_dir):
        raise InputError(f"{where}: made from another scene ({doc.get('scene')!r}); expected the poses of "
                         f"{scene_dir}")
    dets = doc.get("detections")
    if not isinstance(dets, list):
        raise InputError(f"{where}: 'detections' is not a list")
    rejections = doc.get("rejections", [])
    if not isinstance(rejections, list) or not all(isinstance(r, dict) for r in rejections):
        raise InputError(f"{where}: 'rejections' is not a list of refused regions (objects)")
    for k, d in enumerate(dets):
        try:
            T = np.asarray(d["T_cam_obj"], dtype=np.float64)
            score = float(d["score"])
            str(d["part"])
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{where}: detection {k} lacks part, score or T_cam_obj") from None
        if not np.isfinite(score):
            raise InputError(f"{where}: detection {k}: score {score}; expected a finite confidence")
        check = d.get("check_score")
        if check is not None and (isinstance(check, bool) or not isinstance(check, (int, float))
                                  or not np.isfinite(check)):
            raise InputError(f"{where}: detection {k}: check_score {check!r}; expected a finite verification score")
        if (T.shape != (4, 4) or not np.isfinite(T).all() or not np.allclose(T[3], [0, 0, 0, 1])
                or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6) or np.linalg.det(T[:3, :3]) <= 0):
            raise InputError(f"{where}: detection {k}: T_cam_obj is not a finite rigid 4x4 transform (a rotation, "
                             "no reflection, bottom row 0 0 0 1)")
    return doc


def distance_image(part, T_cam_obj, camera):
    """``(H, W) float64``: metres from ``camera``'s centre to the part alone at ``T_cam_obj``
    along each pixel's ray, 0 where it is not seen (rays cast only within its projected box)."""
    from sim.render import Material, RayCaster, part_surface

    T_world_obj = camera.T_world_cam @ np.asarray(T_cam_obj, dtype=np.float64)
    out = np.zeros((camera.height, camera.width))
    v = np.asarray(part.mesh.vertices) @ T_world_obj[:3, :3].T + T_world_obj[:3, 3]
    uv, z = camera.project(v)
    if (z <= 0).any():
        return out
    u0, v0 = np.floor(uv.min(axis=0)).astype(int) - 1
    u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + 1
    u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, camera.width - 1), min(v1, camera.height - 1)
    if u1 < u0 or v1 < v0:
        return out
    origin, dirs, _ = camera.pixel_rays()
    rows, cols = np.mgrid[v0:v1 + 1, u0:u1 + 1]
    idx = (rows * camera.width + cols).ravel()
    hit = RayCaster([part_surface(part, T_world_obj, 0, Material())]).cast(origin, dirs[idx])
    flat = out.reshape(-1)
    flat[idx[hit["valid"]]] = hit["t"][hit["valid"]]
    return out


def test_distance(truth_depth, camera):
    """``(H, W) float64``: the test image's distances (ground-truth z over each ray's z per
    metre), 0 where no surface."""
    _, _, z_per_m = camera.pixel_rays()
    d = np.asarray(truth_depth, dtype=np.float64) / z_per_m.reshape(camera.height, camera.width)
    return np.nan_to_num(d, nan=0.0)


def score_scene(scene, doc, parts, *, trees=None, min_visible=0.1, camera=0):
    """``dict``: the scores of the poses file ``doc`` (:func:`load_poses`) against ``scene``
    (sim.scene_folder.Scene); ``parts`` maps part names to scenes.part.Part; ``trees`` (part
    name -> tree.tree_file.Tree, optional) gives the attitude diagnostics."""
    cam = scene.cameras[camera]
    if doc.get("camera", cam.name) != cam.name:
        raise InputError(f"poses: of camera {doc.get('camera')!r}; expected poses in {cam.name}'s frame")
    truth = scene.truths[camera]
    test = test_distance(truth.depth, cam)
    scale = cam.width / 640.0
    dets = doc["detections"]
    names = sorted({i.part for i in scene.instances} | {str(d["part"]) for d in dets})
    out = {"camera": cam.name, "min_visible": min_visible, "parts": {}, "detections": []}
    for name in names:
        if name not in parts:
            raise InputError(f"part {name!r}: in the poses or the scene but not among the parts given "
                             f"({', '.join(sorted(parts))})")
        part = parts[name]
        sym = scoring_rotations(part)
        diameter = part.diameter
        verts = np.asarray(part.mesh.vertices, dtype=np.float64)
        pts, _ = surface_samples(part.mesh, ADD_POINTS)
        gts = [i for i in scene.instances if i.part == name and i.visible_fraction[camera] > 0]
        ests = [(k, d) for k, d in enumerate(dets) if str(d["part"]) == name]
        E, G = len(ests), len(gts)
        taus = np.array(metrics.THRESHOLDS) * diameter
        err = {m: np.full((E, G), np.inf) for m in ("mssd", "mspd", "add", "adds")}
        vsd = np.ones((len(taus), E, G))
        gt_dist = [distance_image(part, g.T_cam_obj[camera], cam) for g in gts]
        for e, (_, d) in enumerate(ests):
            T = np.asarray(d["T_cam_obj"], dtype=np.float64)
            dist = distance_image(part, T, cam)
            for j, g in enumerate(gts):
                Tg = g.T_cam_obj[camera]
                if np.linalg.norm(T[:3, 3] - Tg[:3, 3]) > PRUNE * diameter:
                    continue  # the vertices' centroid alone errs by over 0.6 diameter (errors stay inf, VSD 1)
                args = (T[:3, :3], T[:3, 3], Tg[:3, :3], Tg[:3, 3])
                err["mssd"][e, j] = metrics.mssd(*args, verts, sym)
                err["mspd"][e, j] = metrics.mspd(*args, cam.K, verts, sym)
                err["add"][e, j] = metrics.add(*args, pts, sym)
                err["adds"][e, j] = metrics.adds(*args, pts)
                if ((dist > 0) & (gt_dist[j] > 0)).any():
                    vsd[:, e, j] = metrics.vsd(dist, gt_dist[j], test, taus)
        scores = np.array([float(d["score"]) for _, d in ests])

        def summary(targets):
            if not targets:
                return {"targets": 0}
            ar_mssd = metrics.average_recall(err["mssd"] / diameter, scores, metrics.THRESHOLDS, targets)
            ar_mspd = metrics.average_recall(err["mspd"] / scale, scores, metrics.MSPD_THRESHOLDS_PX, targets)
            ar_vsd = metrics.average_recall(vsd, scores, metrics.THRESHOLDS, targets)
            return {"targets": len(targets), "AR": float(np.mean([ar_mssd, ar_mspd, ar_vsd])), "AR_MSSD": ar_mssd,
                    "AR_MSPD": ar_mspd, "AR_VSD": ar_vsd,
                    "ADD_recall": metrics.recall(err["add"] / diameter, scores, ADD_THRESHOLD, targets),
                    "ADD-S_recall": metrics.recall(err["adds"] / diameter, scores, ADD_THRESHOLD, targets)}

        vis = np.array([g.visible_fraction[camera] for g in gts])
        levels = {v: [j for j in range(G) if vis[j] >= v] for v in sorted({min_visible, 0.5})}
        out["parts"][name] = {"diameter_m": diameter, "instances_seen": G, "estimates": E,
                              **{f"visible>={v}": summary(targets) for v, targets in levels.items()}}
        # per-stage diagnostics, per detection, against the instance its region came from
        tree = (trees or {}).get(name)
        rows = []
        for e, (k, d) in enumerate(ests):
            row = {"detection": k, "part": name, "score": float(d["score"]), "region": d.get("region")}
            if d.get("check_score") is not None:  # a verified detection's score before its runner-up
                row["check_score"] = float(d["check_score"])
            src = _source(d, truth.instances, cam)
            j = next((j for j, g in enumerate(gts) if g.id == src), None)
            if j is None:
                row["source_instance"] = None
            else:
                g = gts[j]
                Tg, T = g.T_cam_obj[camera], np.asarray(d["T_cam_obj"], dtype=np.float64)
                m = metrics.mssd(T[:3, :3], T[:3, 3], Tg[:3, :3], Tg[:3, 3], verts, sym)
                row.update({"source_instance": int(src), "visible_fraction": float(vis[j]),
                            "rotation_error_deg": float(np.degrees(min(rotation_angle(T[:3, :3].T @ Tg[:3, :3] @ S)
                                                                       for S in sym))),
                            "translation_error_mm": float(np.linalg.norm(T[:3, 3] - Tg[:3, 3]) * 1e3),
                            "mssd_mm": float(m * 1e3), "correct": bool(m < 0.1 * diameter)})
                if tree is not None and d.get("attitude") is not None:
                    seen = tree.groups_seen(Tg[:3, :3], Tg[:3, 3], sym)
                    keys = {tree.attitude_key(g2) for g2 in seen}
                    row["attitude_right"] = bool(tree.attitude_key(d["attitude"]) in keys)
                    row["tree_attitude_right"] = bool(tree.attitude_key(d.get("tree_attitude", d["attitude"])) in keys)
                    row["true_attitudes"] = sorted(f"S{g2 + 1}" for g2 in seen)
            rows.append(row)
        out["detections"] += rows
        outcome = _outcomes(gts, rows, doc, truth.instances, cam)
        for v, targets in levels.items():
            counts = {o: 0 for o in OUTCOMES}
            for j in targets:
                counts[outcome[j]] += 1
            if "region_map" not in doc:  # written before the region map and the refused regions' pixels were kept
                counts["not_read"] = counts["outside_regions"] = None
            out["parts"][name][f"visible>={v}"]["outcomes"] = counts
    return out


def _outcomes(gts, rows, doc, instances, cam):
    """Per ground-truth instance of ``gts``: its outcome (module docstring, :data:`OUTCOMES`),
    from the scored detections ``rows`` of its part and the poses file ``doc``'s rejections and
    region map."""
    from_it = {}
    for row in rows:
        if row.get("source_instance") is not None:
            from_it.setdefault(row["source_instance"], []).append(bool(row["correct"]))
    refused = {_source(r, instances, cam, f"rejection {k}'s region_pixels")
               for k, r in enumerate(doc.get("rejections") or []) if r.get("kind", "unread") in READ_REJECTIONS}
    regions = (decode_mask(doc["region_map"], (cam.height, cam.width), "poses: region_map") if "region_map" in doc
               else None)
    out = []
    for g in gts:
        if any(from_it.get(g.id, ())):
            out.append("found")
        elif g.id in from_it:
            out.append("wrong_pose")
        elif g.id in refused:
            out.append("not_read")
        else:
            seen = instances == g.id
            inside = regions is not None and seen.any() and regions[seen].mean() >= OUTSIDE_SHARE
            out.append("not_tried" if regions is None or inside else "outside_regions")
    return out


def outcomes_text(counts, *, names=False):
    """The targets by outcome (``outcomes`` of :func:`score_scene` or :func:`pool_scores`) as
    text: ``"12 / 6 / 0 / 1 / 1"`` in :data:`OUTCOMES`' order, or with ``names``
    ``"found 12, wrong pose 6, ..."``; ``?`` for a count the poses could not tell, ``-`` for
    none given (scores saved before outcomes were counted)."""
    if not counts:
        return "-"
    shown = ["?" if counts.get(o) is None else str(counts[o]) for o in OUTCOMES]
    if names:
        return ", ".join(f"{o.replace('_', ' ')} {c}" for o, c in zip(OUTCOMES, shown))
    return " / ".join(shown)


def scoring_rotations(part):
    """The part's symmetry rotations as BOP samples them: continuous axes every
    :data:`CONTINUOUS_STEP_DEG` (so an estimate right up to the symmetry scores near zero)."""
    return part.symmetry.rotations(continuous_step_deg=CONTINUOUS_STEP_DEG)


def _source(detection, instances, cam, where="region_pixels"):
    """The ground-truth instance id most of the detection's (or refused region's) region pixels
    show, or None."""
    runs = detection.get("region_pixels")
    if not runs:
        return None
    mask = decode_mask(runs, (cam.height, cam.width), where)
    ids = instances[mask]
    ids = ids[ids >= 0]
    return int(np.bincount(ids).argmax()) if len(ids) else None


def pool_scores(scores, name, *, min_visible=0.5, attitude_visible=0.7, top=5):
    """``dict``: the scores of several scenes (:func:`score_scene` answers, each scored with
    ``min_visible`` among its levels) pooled for part ``name``: AR (MSSD, MSPD, VSD), ADD and
    ADD-S recall over the instances at least ``min_visible`` visible, weighted by each scene's
    targets; per detection from a part, the representative attitude right (after the
    verification and from the tree alone) for instances at least ``attitude_visible``
    visible, the correct ones (MSSD < 0.1 diameter), the median rotation and translation
    errors; the share of each scene's ``top`` best-scored detections that are correct (and
    ``top{top}_correct_by_check``: ranked by ``check_score``, the verification's score without
    its runner-up, where a detection has one); ``found``: the targets with a correct detection
    from their own region (each counted once); ``outcomes``: the targets counted by outcome (:data:`OUTCOMES`; None where a
    scene's poses file could not tell). A number with nothing to count is None."""
    key = f"visible>={min_visible}"
    rows = [s["parts"][name][key] for s in scores if name in s["parts"] and key in s["parts"][name]]
    n = sum(r.get("targets", 0) for r in rows)

    def pooled(k):
        return float(sum(r["targets"] * r[k] for r in rows if r.get("targets")) / n) if n else None

    def share(xs):
        return float(sum(xs) / len(xs)) if xs else None

    dets = [d for s in scores for d in s["detections"] if d["part"] == name]
    sourced = [d for d in dets if d.get("source_instance") is not None]
    seen = [d for d in sourced if d["visible_fraction"] >= attitude_visible and "attitude_right" in d]
    def best(rank):
        return [bool(d.get("correct")) for s in scores
                for d in sorted((d for d in s["detections"] if d["part"] == name), key=rank)[:top]]

    found = {(k, d["source_instance"]) for k, s in enumerate(scores) for d in s["detections"]
             if d["part"] == name and d.get("correct") and d.get("visible_fraction", 0) >= min_visible}
    outcomes = {o: 0 for o in OUTCOMES}
    for r in rows:
        for o in OUTCOMES:
            c = r.get("outcomes", {}).get(o)
            outcomes[o] = None if c is None or outcomes[o] is None else outcomes[o] + c
    return {"scenes": len(scores), "targets": n, "found": len(found), "outcomes": outcomes, "AR": pooled("AR"),
            "AR_MSSD": pooled("AR_MSSD"), "AR_MSPD": pooled("AR_MSPD"), "AR_VSD": pooled("AR_VSD"),
            "ADD_recall": pooled("ADD_recall"),
            "ADD-S_recall": pooled("ADD-S_recall"), "detections": len(dets), "from_a_part": len(sourced),
            "correct": sum(bool(d["correct"]) for d in sourced),
            "attitude_count": len(seen), "attitude_right": share([d["attitude_right"] for d in seen]),
            "tree_attitude_right": share([d["tree_attitude_right"] for d in seen]),
            f"top{top}_correct": share(best(lambda d: -d["score"])),
            f"top{top}_correct_by_check": share(best(lambda d: -d.get("check_score", d["score"]))),
            "rotation_error_deg_median": (float(np.median([d["rotation_error_deg"] for d in sourced]))
                                          if sourced else None),
            "translation_error_mm_median": (float(np.median([d["translation_error_mm"] for d in sourced]))
                                            if sourced else None)}
