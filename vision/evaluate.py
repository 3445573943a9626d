"""How close the maps of a scene are to its ground truth (the maps never see the truth)."""

import numpy as np

from vision.edges import edge_scores, truth_edges
from vision.needle import angular_error_deg
from vision.regions import region_scores


def _stats(values):
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return {"median": None, "p90": None, "count": 0}
    return {"median": float(np.median(values)), "p90": float(np.percentile(values, 90)), "count": int(values.size)}


def bin_workspace(camera, depth, bin_spec):
    """``(H, W) bool``: pixels whose true surface point lies inside the bin (floor, walls' inner
    faces and everything in it), from the true z-depth of ``camera`` (the ground around the bin
    and the walls' tops are out)."""
    H, W = depth.shape
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(camera.K).T
    X = rays * depth[..., None]
    Xw = X @ camera.T_world_cam[:3, :3].T + camera.T_world_cam[:3, 3]
    lx, ly, h = bin_spec.inner_size
    eps = 1e-3
    with np.errstate(invalid="ignore"):
        return ((np.abs(Xw[..., 0]) <= lx / 2 + eps) & (np.abs(Xw[..., 1]) <= ly / 2 + eps)
                & (Xw[..., 2] >= -eps) & (Xw[..., 2] <= h - eps))


def evaluate_maps(maps, truths, instances, *, min_visible=0.5, iou_threshold=0.8, camera=None, bin_spec=None):
    """Scores of :class:`vision.maps.Maps` against a scene's ground truth.

    Parameters
    ----------
    maps : vision.maps.Maps
    truths : sequence of sim.render.CameraTruth
        Per camera.
    instances : sequence of sim.scene_folder.SceneInstance
    min_visible : float
        Instances at least this visible in camera 0 are scored for segmentation.

    Returns
    -------
    dict
        ``needle`` (per camera: angular error over solved pixels and over solved part pixels,
        degrees; solved fraction of the pixels truly lit by all three lights; fraction of
        solved pixels that are not; each over all surfaces and over parts only: the bin
        floor is most of the solved pixels and has no interreflection from parts, so the
        ``_parts`` values are the ones that tell about picking), ``regions`` (for the instances at least
        ``min_visible`` visible, against their detectable pixels and against all their visible
        pixels: best IoU per instance, the fraction at or over ``iou_threshold``, over- and
        under-segmentation; and the matched fraction of the candidates of which at least
        ``min_visible`` of the visible pixels are detectable), ``edges`` (recall, precision within
        2 px), ``depth`` (error in mm over solved pixels with a depth, and coverage of solved
        pixels; the same over solved part pixels and over all part pixels; given ``camera``
        (camera 0) and ``bin_spec``, also over the solved pixels inside the bin, which leaves out
        the ground around it).
    """
    out = {"needle": []}
    for needle, truth in zip(maps.needles, truths):
        solved = needle.solved
        lit3 = truth.lit.all(axis=0) & (truth.instances != -1)
        parts = truth.instances >= 0
        out["needle"].append({
            "error_deg": _stats(angular_error_deg(needle.normals[solved], truth.normals[solved])),
            "error_deg_parts": _stats(angular_error_deg(needle.normals[solved & parts], truth.normals[solved & parts])),
            "solved_of_lit3": float(solved[lit3].mean()) if lit3.any() else None,
            "solved_of_lit3_parts": float(solved[lit3 & parts].mean()) if (lit3 & parts).any() else None,
            "solved_not_lit3": float((~lit3[solved]).mean()) if solved.any() else None,
            "solved_not_lit3_parts": float((~lit3[solved & parts]).mean()) if (solved & parts).any() else None,
            "lit3_of_parts": float(lit3[parts].mean()) if parts.any() else None,
        })
    t0 = truths[0]
    candidates = [i.id for i in instances if i.visible_fraction[0] >= min_visible]
    # The binary map holds only pixels lit by all three lights, so a region can at best be
    # an instance's detectable pixels (visible and lit by all three); it is scored against
    # those, and against all its visible pixels.
    detectable = np.where(t0.lit.all(axis=0), t0.instances, -1)
    out["regions"] = {"count": len(maps.regions), "candidates": len(candidates)}
    for name, truth in (("detectable", detectable), ("visible", t0.instances)):
        seg = region_scores(maps.labels, truth, candidates)
        ious = np.array(list(seg["best_iou"].values()))
        out["regions"][name] = {
            "matched_fraction": float(np.mean(ious >= iou_threshold)) if len(ious) else None,
            "median_best_iou": float(np.median(ious)) if len(ious) else None,
            "over_segmented": len(seg["over_segmented"]), "under_segmented": len(seg["under_segmented"]),
            "best_iou": {str(k): v for k, v in seg["best_iou"].items()},
        }
    seen = [i for i in candidates if (detectable == i).sum() >= min_visible * (t0.instances == i).sum()]
    ious = np.array([out["regions"]["detectable"]["best_iou"][str(i)] for i in seen])
    out["regions"]["detectable_candidates"] = len(seen)
    out["regions"]["matched_fraction_of_detectable_candidates"] = (float(np.mean(ious >= iou_threshold))
                                                                   if len(ious) else None)
    recall, precision = edge_scores(maps.edges.edges, truth_edges(t0.depth, t0.normals, t0.instances))
    out["edges"] = {"recall": recall, "precision": precision}
    solved = maps.needles[0].solved
    known = np.isfinite(maps.depth) & np.isfinite(t0.depth)
    err = np.abs(maps.depth - t0.depth) * 1e3
    parts = t0.instances >= 0
    sp = solved & parts
    out["depth"] = {
        "error_mm": _stats(err[known & solved]),
        "coverage_of_solved": float((known & solved).sum() / max(solved.sum(), 1)),
        "error_mm_solved_parts": _stats(err[known & sp]),
        "coverage_of_solved_parts": float((known & sp).sum() / max(sp.sum(), 1)),
        "error_mm_parts": _stats(err[known & parts]),
        "coverage_of_parts": float((known & parts).sum() / max(parts.sum(), 1)),
    }
    if camera is not None and bin_spec is not None:
        sb = solved & bin_workspace(camera, t0.depth, bin_spec)
        out["depth"]["error_mm_solved_in_bin"] = _stats(err[known & sb])
        out["depth"]["coverage_of_solved_in_bin"] = float((known & sb).sum() / max(sb.sum(), 1))
    return out
