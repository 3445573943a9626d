"""Pictures of the maps for people, like the paper's Fig. 3: needles, binary map, regions,
edges, depth and error maps. Display only; nothing here feeds recognition."""

import numpy as np

from sim.contact_sheet import depth_colours, exposure, label, normal_colours, tone_map


def needle_picture(normals, solved, background, *, step=12, length=None):
    """Needles on a subsampled grid over the tone-mapped image (Fig. 3b).

    Each needle starts at its pixel and points along the normal's image-plane component
    (x right, y down), as a surface normal seen from the camera: long where the surface is
    steep, a dot where it faces the camera.

    Parameters
    ----------
    normals : (H, W, 3) float, camera frame.
    solved : (H, W) bool
    background : (H, W, 3) uint8
    step : int
        Grid spacing, pixels.

    Returns
    -------
    (H, W, 3) uint8
    """
    import cv2

    img = (background * 0.45).astype(np.uint8)
    length = length or 0.9 * step
    H, W = solved.shape
    for v in range(step // 2, H, step):
        for u in range(step // 2, W, step):
            if not solved[v, u]:
                continue
            n = normals[v, u]
            tip = (int(round(u + length * n[0])), int(round(v + length * n[1])))
            cv2.line(img, (u, v), tip, (255, 230, 80), 1, cv2.LINE_AA)
            cv2.circle(img, (u, v), 1, (255, 120, 40), -1)
    return img


def label_colours(labels):
    """``(H, W, 3) uint8``: a fixed colour per region label, 0 black."""
    labels = np.asarray(labels)
    palette = np.random.default_rng(11).integers(60, 256, size=(int(labels.max(initial=0)) + 1, 3)).astype(np.uint8)
    palette[0] = 0
    return palette[labels]


def error_colours(error, limit):
    """``(H, W, 3) uint8``: error from 0 (black) to ``limit`` and above (white, through red);
    NaN (not measured) dark blue."""
    e = np.asarray(error, dtype=np.float64)
    x = np.clip(np.nan_to_num(e / limit, nan=0.0), 0, 1)
    out = np.stack([np.clip(2 * x, 0, 1), np.clip(2 * x - 1, 0, 1), np.clip(2 * x - 1, 0, 1)], axis=-1)
    out = np.round(out * 255).astype(np.uint8)
    out[np.isnan(e)] = (20, 20, 60)
    return out


def maps_sheet(images, maps, truth, *, max_tile_width=480):
    """One picture of camera 0's maps: image, needles, needle colours, binary map, regions,
    edges, depth, and the needle and depth errors against ground truth.

    Parameters
    ----------
    images : (L, H, W) float, camera 0's linear images.
    maps : vision.maps.Maps
    truth : sim.render.CameraTruth, camera 0.
    """
    import cv2

    from vision.needle import angular_error_deg

    nm = maps.needles[0]
    shown = tone_map(np.mean(images, axis=0), exposure(images))
    angle = np.full(nm.solved.shape, np.nan)
    angle[nm.solved] = angular_error_deg(nm.normals[nm.solved], truth.normals[nm.solved])
    depth_err = np.abs(maps.depth - truth.depth) * 1e3
    known = np.isfinite(truth.depth)
    scale = tuple(np.percentile(truth.depth[known], [1, 99])) if known.any() else None
    edges = np.zeros(shown.shape, np.uint8)
    edges[maps.edges.edges] = 255
    binary = np.repeat((nm.solved * 255).astype(np.uint8)[..., None], 3, axis=2)
    tiles = [(shown, "mean of the three images"), (needle_picture(nm.normals, nm.solved, shown), "needle map"),
             (normal_colours(nm.normals), "needle map (colours)"), (binary, "binary map"),
             (label_colours(maps.labels), f"regions ({len(maps.regions)})"), (edges, "edge map"),
             (depth_colours(maps.depth, scale), "depth map (stereo)"),
             (depth_colours(truth.depth, scale), "depth, ground truth (same scale)"),
             (error_colours(angle, 10.0), "needle error 0-10 deg"), (error_colours(depth_err, 10.0), "depth error 0-10 mm")]

    def fit(t):
        h, w = t.shape[:2]
        return t if w <= max_tile_width else cv2.resize(t, (max_tile_width, round(h * max_tile_width / w)),
                                                        interpolation=cv2.INTER_AREA)

    row = [label(fit(t), text) for t, text in tiles]
    return np.concatenate([np.concatenate(row[:5], axis=1), np.concatenate(row[5:], axis=1)], axis=0)


def recognition_picture(background, silhouettes, *, correct=None, scores=None, fills=None):
    """The recognised parts over the image (like the paper's Fig. 4d): each detection's
    predicted silhouette outlined, green where ``correct[k]`` is True, red where False, yellow
    where unknown, with its rank and score; its target region filled faintly.

    Parameters
    ----------
    background : (H, W, 3) uint8
    silhouettes : sequence of (H, W) bool
        Each detection's predicted visible pixels (best first).
    correct, scores : sequence, optional
        Per detection: right against the ground truth (bool or None), and its confidence.
    fills : sequence of (H, W) bool, optional
        Per detection, its target region's pixels.

    Returns
    -------
    (H, W, 3) uint8
    """
    import cv2

    img = (np.asarray(background, dtype=np.float64) * 0.6).astype(np.uint8)
    for k, mask in enumerate(silhouettes):
        ok = None if correct is None else correct[k]
        colour = (60, 220, 60) if ok is True else (230, 60, 60) if ok is False else (240, 220, 60)
        if fills is not None and fills[k] is not None:
            fill = np.asarray(fills[k], dtype=bool)
            img[fill] = (0.6 * img[fill] + 0.4 * np.array(colour)).astype(np.uint8)
        m = cv2.morphologyEx(np.asarray(mask, dtype=np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
        contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(img, contours, -1, colour, 1, cv2.LINE_AA)
        v, u = np.nonzero(m)
        if len(u):
            text = f"{k + 1}" + (f" {scores[k]:.2f}" if scores is not None else "")
            cv2.putText(img, text, (int(u.mean()) - 8, int(v.mean()) + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.35, colour, 1,
                        cv2.LINE_AA)
    return img
