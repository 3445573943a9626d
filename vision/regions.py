"""Regions of the binary map: isolated regions, split where the needle map jumps.

The paper labels the binary map (1 where photometric stereo determined the orientation) into
isolated regions; a part is often seen as several, separated by its own shadows and dark
faces ("brother regions"). Two parts touching in the image would still form one region, so
a region is also split where the orientation jumps between neighbouring pixels by more than
``max_jump_deg``: at an occluding boundary, and at a sharp edge between two faces of one part
that are both lit (a region is then a face, or faces that meet smoothly).

Given the depth map, the faces are then grouped back into parts: two face regions that touch
in the image (within ``reach`` pixels) are one part's faces when their planes meet where they
touch (the depths the two planes predict along the shared boundary agree within
``max_step``), the edge is convex (each face's centre lies behind the other's plane), and
their albedos agree. An occluding boundary has a depth step; a part resting on another meets
it in a concave edge; the floor has another albedo. What this cannot group: a part's faces
that meet in a concave edge (the step of an L-shaped block stays two regions), and faces
separated by shadow (the paper's brother regions, which the recognizer relates).

Pixel coordinates are OpenCV's (u to the right, v down); normals are in the camera frame.
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError
from vision.features import mask_moments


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


def label_regions(solved, normals, albedo=None, *, depth=None, K=None, max_jump_deg=25.0, max_albedo_ratio=1.25,
                  min_area=20, max_step=0.003, reach=2):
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
    depth : (H, W) float, optional
        z-depth, metres, camera frame, NaN where unknown; with ``K``, faces are grouped into
        parts (module docstring).
    K : (3, 3) float, optional
        The camera's intrinsics, to place the depth map's pixels in space.
    max_jump_deg : float
        Largest angle between 4-neighbours' normals inside one face.
    min_area : int
        Pixels; smaller pieces are left unlabelled (0).
    max_step : float
        Metres: largest median disagreement of two faces' planes along their boundary for
        them to be grouped.
    reach : int
        Pixels: faces this close in the image touch (edge pixels between them are often not
        solved).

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
    comp = comp.reshape(H, W)
    if depth is not None:
        if K is None:
            raise InputError("K: missing; grouping faces by depth needs the camera's intrinsics")
        comp = _group_faces(comp, n, log_rho if albedo is not None else None, depth, K, min_area=min_area,
                            max_step=max_step, max_log_ratio=np.log(max_albedo_ratio), reach=reach)
    comp = comp.ravel()
    ids, first, counts = np.unique(comp[comp >= 0], return_index=True, return_counts=True)
    first = np.flatnonzero(comp >= 0)[first]
    keep = counts >= min_area
    order = np.lexsort((first[keep], -counts[keep]))  # by area, then by first pixel
    relabel = np.zeros(comp.max() + 2 if comp.size else 1, dtype=np.int32)
    relabel[ids[keep][order]] = np.arange(1, keep.sum() + 1, dtype=np.int32)
    labels = np.where(comp >= 0, relabel[comp], 0).astype(np.int32).reshape(H, W)
    return labels, tuple(_region(labels, k, n) for k in range(1, int(keep.sum()) + 1))


def _group_faces(comp, normals, log_rho, depth, K, *, min_area, max_step, max_log_ratio, reach):
    """Union the face components (``comp``, -1 outside) that are faces of one part."""
    z = np.asarray(depth, dtype=np.float64)
    K = np.asarray(K, dtype=np.float64)
    H, W = comp.shape
    if z.shape != (H, W):
        raise InputError(f"depth: shape {z.shape}; expected {(H, W)}")
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0:
        raise InputError(f"K: {K.tolist()!r}; expected a 3x3 pinhole matrix")
    if not (isinstance(reach, int) and 1 <= reach < min(H, W)) or not max_step > 0:
        raise InputError(f"reach {reach!r}, max_step {max_step!r}: expected 1 <= reach < {min(H, W)} pixels and "
                         "a positive step in metres")
    ids, dense = np.unique(comp, return_inverse=True)  # dense ids; -1 (outside) stays first
    dense = dense.reshape(H, W).astype(np.int64) - (1 if ids[0] < 0 else 0)
    if ids[0] < 0:
        ids = ids[1:]
    count = len(ids)
    if count < 2:
        return comp
    comp = dense
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    ray = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(K).T  # z = 1
    X = ray * z[..., None]
    # Per face: area, mean normal, plane offset (median of n . X), centre in space, albedo.
    inside = comp >= 0
    c = comp[inside]
    area = np.bincount(c, minlength=count)
    nsum = np.stack([np.bincount(c, normals[inside][:, k], minlength=count) for k in range(3)], axis=1)
    nface = nsum / np.maximum(np.linalg.norm(nsum, axis=1, keepdims=True), 1e-12)
    known = inside & np.isfinite(z)
    ck = comp[known]
    nknown = np.bincount(ck, minlength=count)
    offset = np.full(count, np.nan)
    centre = np.full((count, 3), np.nan)
    Xk = X[known]
    dots = np.einsum("ic,ic->i", Xk, nface[ck])
    order = np.argsort(ck, kind="stable")
    groups = np.split(order, np.cumsum(nknown)[:-1])
    for f in np.flatnonzero((area >= min_area) & (nknown >= min(10, min_area))):
        offset[f] = np.median(dots[groups[f]])
        centre[f] = np.median(Xk[groups[f]], axis=0)
    if log_rho is not None:
        rho = np.bincount(c, log_rho[inside], minlength=count) / np.maximum(area, 1)
    usable = np.isfinite(offset)
    faces = comp
    comp = np.where(usable[np.maximum(comp, 0)] & (comp >= 0), comp, -1)  # slivers (and faces without depth) join nothing
    # Boundary pixels between faces a, b: pixel p of a with a pixel of b within reach.
    pairs, steps = [], []
    for dv in range(-reach, reach + 1):
        for du in range(-reach, reach + 1):
            if (dv, du) <= (0, 0):
                continue
            a = comp[max(0, -dv):H - max(0, dv), max(0, -du):W - max(0, du)]
            b = comp[max(0, dv):H - max(0, -dv), max(0, du):W - max(0, -du)]
            touch = (a >= 0) & (b >= 0) & (a != b)
            fa, fb = a[touch], b[touch]
            ok = usable[fa] & usable[fb]
            fa, fb = fa[ok], fb[ok]
            r = ray[max(0, -dv):H - max(0, dv), max(0, -du):W - max(0, du)][touch][ok]
            za = offset[fa] / np.einsum("ic,ic->i", r, nface[fa])
            zb = offset[fb] / np.einsum("ic,ic->i", r, nface[fb])
            lo, hi = np.minimum(fa, fb), np.maximum(fa, fb)
            pairs.append(lo * count + hi)
            steps.append(np.abs(za - zb))
    if not pairs:
        return comp
    pairs, steps = np.concatenate(pairs), np.concatenate(steps)
    order = np.argsort(pairs, kind="stable")
    keys, length = np.unique(pairs[order], return_counts=True)
    parent = np.arange(count)

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for key, chunk in zip(keys, np.split(steps[order], np.cumsum(length)[:-1])):
        if len(chunk) < 2 * reach + 1:
            continue  # touching at a corner only
        a, b = divmod(int(key), count)
        if not np.median(chunk) <= max_step:
            continue
        if log_rho is not None and abs(rho[a] - rho[b]) > max_log_ratio:
            continue
        gap = centre[b] - centre[a]
        margin = 0.1 * np.linalg.norm(gap)  # about 6 deg: coplanar faces of two parts are not a convex edge
        if not (nface[a] @ gap < -margin and nface[b] @ -gap < -margin):
            continue  # concave or flat: parts resting on each other, side by side, or on the floor
        parent[find(a)] = find(b)
    roots = np.array([find(f) for f in range(count)])
    return np.where(faces >= 0, roots[np.maximum(faces, 0)], -1)


def _region(labels, k, normals):
    mask = labels == k
    m = mask_moments(mask)
    v, u = np.nonzero(mask)
    mean = normals[v, u].sum(axis=0)
    return Region(k, m.area, m.centroid, m.second, m.major_axis, m.elongation, mean / np.linalg.norm(mean),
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
