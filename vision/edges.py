"""The edge map: where brightness changes abruptly, and which way, from the linear images.

Brightness of a matte face is ``albedo x irradiance x cos``; an edge of a part shows as a
jump of it under at least one of the three lights. Each image is smoothed (Gaussian of
``sigma`` pixels) and differentiated in the log domain, so a jump is measured as a ratio and
one threshold serves bright and dim faces alike (``floor`` keeps the log of near-black
shadow pixels from turning noise into edges). Canny's non-maximum suppression and hysteresis
(OpenCV's, on our derivatives) thin and link them, per light and on the combined gradient
(at each pixel the strongest of the three lights).

Against :func:`truth_edges` within 2 pixels, recall and precision are in
``benchmarks/results/maps.md``. Most unmatched edges are real brightness edges that are not
edges of a part: cast-shadow boundaries, and speckle in deep shadow. The combined
direction's sign follows the strongest light: read it modulo pi.

Directions are those of the brightness gradient, in radians, in image coordinates (u to the
right, v down): ``atan2(dv, du)``, perpendicular to the edge line; the recognizer searches
the map at predicted places and directions.
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError

GRADIENT_SCALE = 1000.0  # log-brightness units to OpenCV Canny's int16 derivatives


@dataclass(frozen=True, eq=False)
class EdgeMap:
    """Edges of one camera's images.

    Attributes
    ----------
    edges : (H, W) bool
        Edge pixels of the combined gradient.
    direction : (H, W) float32
        Radians, ``atan2(dv, du)`` of the combined log-brightness gradient (u right, v down).
    strength : (H, W) float32
        Magnitude of the combined log-brightness gradient per pixel.
    per_light : (L, H, W) bool
        Edge pixels of each image alone.
    """

    edges: np.ndarray
    direction: np.ndarray
    strength: np.ndarray
    per_light: np.ndarray


def edge_map(images, *, sigma=1.0, low=0.08, high=0.2, floor=0.01):
    """Edges from brightness derivatives of linear images.

    Parameters
    ----------
    images : (L, H, W) float
        Linear radiance, one image per light (L >= 1).
    sigma : float
        Gaussian smoothing in pixels before differentiating.
    low, high : float
        Hysteresis thresholds on the log-brightness gradient per pixel (0.2: a 20% change of
        brightness per pixel).
    floor : float
        Fraction of each image's 99th percentile added before the log.

    Returns
    -------
    EdgeMap
    """
    import cv2

    I = np.asarray(images)
    if I.ndim != 3 or I.shape[0] < 1:
        raise InputError(f"images: shape {I.shape}; expected (L, H, W), one linear image per light")
    if not np.issubdtype(I.dtype, np.floating) or not np.isfinite(I).all() or (I < 0).any():
        raise InputError("images: expected finite, non-negative linear float radiance")
    if not 0 < low <= high:
        raise InputError(f"low {low!r}, high {high!r}: expected 0 < low <= high")
    if sigma <= 0 or floor <= 0:
        raise InputError(f"sigma {sigma!r}, floor {floor!r}: expected both positive")
    grads = []
    for img in I.astype(np.float32):
        top = float(np.percentile(img, 99)) or 1.0
        logimg = np.log(img + floor * top)
        smooth = cv2.GaussianBlur(logimg, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
        du = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8, borderType=cv2.BORDER_REPLICATE)
        dv = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8, borderType=cv2.BORDER_REPLICATE)
        grads.append((du, dv))
    per_light = np.stack([_canny(du, dv, low, high) for du, dv in grads])
    du = np.stack([g[0] for g in grads])
    dv = np.stack([g[1] for g in grads])
    mag = np.hypot(du, dv)
    best = np.argmax(mag, axis=0)[None]
    cdu, cdv = np.take_along_axis(du, best, 0)[0], np.take_along_axis(dv, best, 0)[0]
    return EdgeMap(_canny(cdu, cdv, low, high), np.arctan2(cdv, cdu).astype(np.float32),
                   np.hypot(cdu, cdv).astype(np.float32), per_light)


def _canny(du, dv, low, high):
    import cv2

    scale = GRADIENT_SCALE
    limit = np.iinfo(np.int16).max
    dx = np.clip(np.round(du * scale), -limit, limit).astype(np.int16)
    dy = np.clip(np.round(dv * scale), -limit, limit).astype(np.int16)
    return cv2.Canny(dx, dy, low * scale, high * scale, L2gradient=True) > 0


def truth_edges(depth, normals, instances, *, depth_jump=0.003, angle_deg=20.0):
    """``(H, W) bool``: ground-truth discontinuities of one camera.

    A pixel is an edge where, towards its right or lower neighbour, the instance changes, the
    normal turns by more than ``angle_deg``, or the z-depth jumps: by more than
    ``depth_jump`` metres and by more than twice the depth step next to the pair on its
    flatter side (so a surface seen at a grazing angle, whose depth changes fast but
    smoothly, is not an edge). Both pixels of such a pair are marked.
    """
    d = np.asarray(depth, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    ids = np.asarray(instances)
    out = np.zeros(ids.shape, dtype=bool)
    cos = np.cos(np.radians(angle_deg))
    for axis in (0, 1):
        dd = np.abs(np.diff(d, axis=axis))  # step between pixel i and i+1 along the axis
        before = np.full_like(dd, np.inf)  # step between i-1 and i
        after = np.full_like(dd, np.inf)  # step between i+1 and i+2
        sl = [slice(None)] * 2
        sr = [slice(None)] * 2
        sl[axis], sr[axis] = slice(1, None), slice(None, -1)
        before[tuple(sl)] = dd[tuple(sr)]
        after[tuple(sr)] = dd[tuple(sl)]
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        a, b = tuple(a), tuple(b)
        with np.errstate(invalid="ignore"):
            flatter = np.fmin(before, after)
            depth_edge = (dd > depth_jump) & (dd > 2 * flatter)
            jump = (ids[a] != ids[b]) | depth_edge | (np.sum(n[a] * n[b], axis=-1) < cos)
        jump |= np.isnan(d[a]) != np.isnan(d[b])
        out[a] |= jump
        out[b] |= jump
    return out


def edge_scores(found, truth, *, tolerance=2.0):
    """Recall and precision of edge pixels within ``tolerance`` pixels.

    Parameters
    ----------
    found, truth : (H, W) bool

    Returns
    -------
    recall : float or None
        Fraction of true edge pixels with a found edge within the tolerance (None: no true edges).
    precision : float or None
        Fraction of found edge pixels with a true edge within the tolerance (None: none found).
    """
    import cv2

    found, truth = np.asarray(found, bool), np.asarray(truth, bool)
    if found.shape != truth.shape:
        raise InputError(f"found {found.shape} and truth {truth.shape}: expected the same (H, W)")

    def distance_to(mask):
        return cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)

    recall = float(np.mean(distance_to(found)[truth] <= tolerance)) if truth.any() else None
    precision = float(np.mean(distance_to(truth)[found] <= tolerance)) if found.any() else None
    return recall, precision
