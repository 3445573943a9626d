"""Pictures of a scene for people: tone-mapped images, depth, normals and instances.

Display only. The linear images are scaled by one exposure shared by all of them (so the
lights' relative brightness shows) and sRGB-encoded; nothing here feeds the vision stack.
"""

import numpy as np

from sim.render import BIN_ID, NO_SURFACE

TILE_LABEL_HEIGHT = 18  # pixels of the caption band on each tile


def exposure(images, *, percentile=99.5):
    """The scale that maps the ``percentile`` of all ``images`` (linear, any shape) to 0.9."""
    values = np.concatenate([np.asarray(i, dtype=np.float64).ravel() for i in images])
    values = values[np.isfinite(values)]
    top = np.percentile(values, percentile) if values.size else 0.0
    return 0.9 / top if top > 0 else 1.0


def tone_map(image, scale):
    """``(H, W, 3) uint8`` sRGB display of a linear ``(H, W)`` image times ``scale``."""
    x = np.clip(np.nan_to_num(np.asarray(image, dtype=np.float64) * scale), 0.0, 1.0)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    g = np.round(srgb * 255).astype(np.uint8)
    return np.repeat(g[..., None], 3, axis=2)


def depth_colours(depth, limits=None):
    """``(H, W, 3) uint8``: near surfaces bright (turbo colour map), no surface black.

    ``limits``: (near, far) metres of the colour scale (default: the 1st and 99th percentile),
    so that two depth maps can be drawn on one scale."""
    import cv2

    d = np.asarray(depth, dtype=np.float64)
    ok = np.isfinite(d)
    out = np.zeros(d.shape + (3,), dtype=np.uint8)
    if ok.any():
        lo, hi = np.percentile(d[ok], [1, 99]) if limits is None else limits
        x = np.clip((hi - d) / max(hi - lo, 1e-9), 0, 1)
        turbo = cv2.applyColorMap(np.round(np.where(ok, x, 0) * 255).astype(np.uint8), cv2.COLORMAP_TURBO)
        out[ok] = turbo[..., ::-1][ok]
    return out


def normal_colours(normals):
    """``(H, W, 3) uint8`` of camera-frame normals: red = image right, green = image up,
    blue = towards the camera (the usual normal-map colours); no surface black."""
    n = np.asarray(normals, dtype=np.float64)
    rgb = np.stack([n[..., 0], -n[..., 1], -n[..., 2]], axis=-1)
    out = np.round((rgb + 1) * 127.5).clip(0, 255).astype(np.uint8)
    out[np.linalg.norm(n, axis=-1) == 0] = 0
    return out


def instance_colours(instances):
    """``(H, W, 3) uint8``: a fixed colour per instance id, the bin grey, nothing black."""
    ids = np.asarray(instances)
    rng = np.random.default_rng(7)
    palette = rng.integers(60, 256, size=(int(ids.max(initial=0)) + 1, 3)).astype(np.uint8)
    out = np.zeros(ids.shape + (3,), dtype=np.uint8)
    parts = ids >= 0
    out[parts] = palette[ids[parts]]
    out[ids == BIN_ID] = 70
    out[ids == NO_SURFACE] = 0
    return out


def label(tile, text):
    """A copy of ``tile`` ((H, W, 3) uint8) with ``text`` in a dark band at the top."""
    import cv2

    tile = tile.copy()
    band = min(TILE_LABEL_HEIGHT, tile.shape[0])
    tile[:band] = (tile[:band] * 0.35).astype(np.uint8)
    cv2.putText(tile, text, (4, band - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
    return tile


def contact_sheet(images, truths, *, camera_names, light_names, max_tile_width=400):
    """One picture of a scene: a row per camera of its images, depth, normals and instances.

    Parameters
    ----------
    images : (C, L, H, W) float32, linear radiance.
    truths : sequence of C sim.render.CameraTruth
    camera_names, light_names : sequences of str

    Returns
    -------
    (C * h, (L + 3) * w, 3) uint8, RGB, tiles downscaled to at most ``max_tile_width``.
    """
    images = np.asarray(images)
    scale = exposure(images)
    rows = []
    for c, truth in enumerate(truths):
        tiles = [(tone_map(images[c, k], scale), light_names[k]) for k in range(images.shape[1])]
        tiles += [(depth_colours(truth.depth), "depth"), (normal_colours(truth.normals), "normals"),
                  (instance_colours(truth.instances), "instances")]
        rows.append(np.concatenate([label(_fit(t, max_tile_width), f"{camera_names[c]} {text}")
                                    for t, text in tiles], axis=1))
    return np.concatenate(rows, axis=0)


def _fit(tile, max_width):
    import cv2

    h, w = tile.shape[:2]
    if w <= max_width:
        return tile
    return cv2.resize(tile, (max_width, round(h * max_width / w)), interpolation=cv2.INTER_AREA)
