"""Regions of the binary map: isolated regions, split where the needle map jumps.

The paper labels the binary map (1 where photometric stereo determined the orientation) into
isolated regions; a part is often seen as several, separated by its own shadows and dark
faces ("brother regions"). Two parts touching in the image would still form one region, so
a region is also split where the orientation jumps between neighbouring pixels by more than
``max_jump_deg``: at an occluding boundary, and at a sharp edge between two faces of one part
that are both lit (a region is then a face, or faces that meet smoothly).

Pixel coordinates are OpenCV's (u to the right, v down); normals are in the camera frame.
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError


@dataclass(frozen=True, eq=False)
class Region:
    """One region of the binary map.

    Attributes
    ----------
    label : int
        Its value in the label image (1, 2, ...).
    area : int
        Pixels.
    centroid : (2,) float64
        Mass centre ``(u, v)``, pixels.
    moments : (3,) float64
        Central second moments ``(mu_uu, mu_uv, mu_vv)`` per pixel of area, pixels^2.
    major_axis : float
        Radians, ``atan2(dv, du)`` in (-pi/2, pi/2], of the direction in which the region is
        longest (the eigenvector of the largest second moment; the axis of *least* moment of
        inertia of the region as a lamina).
    elongation : float
        Ratio of the smaller to the larger second moment eigenvalue (1: no unique direction).
    mean_normal : (3,) float64
        Unit mean of its needle map normals, camera frame.
    bbox : (4,) int
        ``u0, v0, u1, v1``, inclusive.
    """

    label: int
    area: int
    centroid: np.ndarray
    moments: np.ndarray
    major_axis: float
    elongation: float
    mean_normal: np.ndarray
    bbox: tuple


def label_regions(solved, normals, albedo=None, *, max_jump_deg=25.0, max_albedo_ratio=1.25, min_area=20):
    """Split the binary map into regions.

    Parameters
    ----------
    solved : (H, W) bool
        The binary map.
    normals : (H, W, 3) float
        Unit normals (camera frame) where ``solved``.
    albedo : (H, W) float, optional
        Albedo where ``solved``; when given, a region is also split where the albedo of
        4-neighbours differs by more than a factor ``max_albedo_ratio`` (a part against the
        bin floor that happens to face the same way).
    max_jump_deg : float
        Largest angle between 4-neighbours' normals inside one region.
    min_area : int
        Pixels; smaller pieces are left unlabelled (0).

    Returns
    -------
    labels : (H, W) int32
        0 outside every region, else the region's label; labels are numbered by decreasing
        area, ties by position (deterministic).
    regions : tuple of Region
        In label order.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    solved = np.asarray(solved)
    n = np.asarray(normals, dtype=np.float64)
    if solved.ndim != 2 or solved.dtype != bool:
        raise InputError(f"solved: {solved.dtype} array of shape {solved.shape}; expected (H, W) bool")
    if n.shape != solved.shape + (3,):
        raise InputError(f"normals: shape {n.shape}; expected {solved.shape + (3,)}")
    if not np.isfinite(n[solved]).all():
        raise InputError("normals: non-finite values where solved; expected unit normals")
    if albedo is not None:
        rho = np.asarray(albedo, dtype=np.float64)
        if rho.shape != solved.shape or not (np.isfinite(rho[solved]).all() and (rho[solved] > 0).all()):
            raise InputError(f"albedo: shape {rho.shape}; expected {solved.shape}, positive where solved")
        log_rho = np.log(np.where(solved, rho, 1.0))
    H, W = solved.shape
    index = np.arange(H * W).reshape(H, W)
    cos = np.cos(np.radians(max_jump_deg))
    rows, cols = [], []
    for a, b in (((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
                 ((slice(None, -1), slice(None)), (slice(1, None), slice(None)))):
        join = solved[a] & solved[b] & (np.sum(n[a] * n[b], axis=-1) >= cos)
        if albedo is not None:
            join &= np.abs(log_rho[a] - log_rho[b]) <= np.log(max_albedo_ratio)
        rows.append(index[a][join])
        cols.append(index[b][join])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(H * W, H * W))
    _, comp = connected_components(graph, directed=False)
    comp = np.where(solved.ravel(), comp, -1)
    ids, first, counts = np.unique(comp[comp >= 0], return_index=True, return_counts=True)
    first = np.flatnonzero(comp >= 0)[first]
    keep = counts >= min_area
    order = np.lexsort((first[keep], -counts[keep]))  # by area, then by first pixel
    relabel = np.zeros(comp.max() + 2 if comp.size else 1, dtype=np.int32)
    relabel[ids[keep][order]] = np.arange(1, keep.sum() + 1, dtype=np.int32)
    labels = np.where(comp >= 0, relabel[comp], 0).astype(np.int32).reshape(H, W)
    return labels, tuple(_region(labels, k, n) for k in range(1, int(keep.sum()) + 1))


def _region(labels, k, normals):
    v, u = np.nonzero(labels == k)
    cu, cv = u.mean(), v.mean()
    du, dv = u - cu, v - cv
    m = np.array([np.mean(du * du), np.mean(du * dv), np.mean(dv * dv)])
    evals, evecs = np.linalg.eigh(np.array([[m[0], m[1]], [m[1], m[2]]]))
    major = evecs[:, 1]
    angle = float(np.arctan2(major[1], major[0]))
    if angle <= -np.pi / 2:
        angle += np.pi
    elif angle > np.pi / 2:
        angle -= np.pi
    mean = normals[v, u].sum(axis=0)
    return Region(k, int(len(u)), np.array([cu, cv]), m, angle,
                  float(evals[0] / evals[1]) if evals[1] > 0 else 1.0, mean / np.linalg.norm(mean),
                  (int(u.min()), int(v.min()), int(u.max()), int(v.max())))


def region_scores(labels, instances, candidates):
    """Segmentation quality against ground truth.

    Parameters
    ----------
    labels : (H, W) int
        Region labels (0: none).
    instances : (H, W) int
        Ground-truth instance ids (negative: not a part).
    candidates : sequence of int
        The instance ids to score (e.g. those with visible fraction >= 0.5).

    Returns
    -------
    dict
        ``best_iou``: {id: IoU of its best-matching region}; ``over_segmented``: instances
        that are the majority instance of two or more regions; ``under_segmented``: regions
        of which two or more instances each cover at least 10%.
    """
    labels, instances = np.asarray(labels), np.asarray(instances)
    if labels.shape != instances.shape:
        raise InputError(f"labels {labels.shape} and instances {instances.shape}: expected the same (H, W)")
    n_regions = int(labels.max(initial=0))
    n_inst = int(max(instances.max(initial=-1), max(candidates, default=-1))) + 1
    both = (labels > 0) & (instances >= 0)
    joint = np.zeros((n_regions + 1, n_inst), dtype=np.int64)
    np.add.at(joint, (labels[both], instances[both]), 1)
    region_area = np.bincount(labels.ravel(), minlength=n_regions + 1)
    inst_area = np.bincount(instances[instances >= 0], minlength=n_inst)
    best = {}
    for i in candidates:
        inter = joint[1:, i]
        union = region_area[1:] + inst_area[i] - inter
        best[int(i)] = float((inter / np.maximum(union, 1)).max(initial=0.0))
    majority = joint[1:].argmax(axis=1)
    has_part = joint[1:].sum(axis=1) > 0
    over = [int(i) for i in range(n_inst) if np.sum(has_part & (majority == i)) >= 2]
    share = joint[1:] / np.maximum(region_area[1:, None], 1)
    under = [int(k + 1) for k in range(n_regions) if np.sum(share[k] >= 0.1) >= 2]
    return {"best_iou": best, "over_segmented": over, "under_segmented": under}
