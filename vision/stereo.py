"""The depth map from the stereo pair: rectify from the calibration, match, triangulate.

Both cameras see the same Lambertian surfaces under the same distant light, so a surface
point has the same radiance in both cameras' image of one light, cast shadows included: the
three images of a camera are matched as one three-channel image (semi-global block matching,
OpenCV's SGBM, on log-brightness coded in 8 bits), which sees the edges between faces and
the shadow boundaries that a single image of a matte, textureless face lacks; inside a face
it has nothing to match, and SGBM's smoothness term carries the disparity across.

Accuracy and coverage: ``benchmarks/results/maps.md``. Matching on the needle and albedo
maps, and filling planar regions from the needle map (the paper's region-based stereo), are
not here yet: a plane fit per region was tried on one scene and did not lower the error.

Depth is z in camera 0's frame (OpenCV), metres, NaN where unknown.
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError


@dataclass(frozen=True, eq=False)
class Rectification:
    """Rectifying rotations and projections of a camera pair (OpenCV ``stereoRectify``).

    Attributes
    ----------
    R0, R1 : (3, 3) float64
        Rotation of each camera's frame into its rectified frame.
    P0, P1 : (3, 4) float64
        Projections of the rectified frames; ``P1[0, 3] = -f * baseline``; the principal
        points may differ along x, so disparity ``d = f * baseline / z + P0[0, 2] - P1[0, 2]``.
    size : (W, H)
    """

    R0: np.ndarray
    R1: np.ndarray
    P0: np.ndarray
    P1: np.ndarray
    size: tuple

    @property
    def focal(self):
        return float(self.P0[0, 0])

    @property
    def offset(self):
        """``P0[0, 2] - P1[0, 2]``: the disparity of a point at infinity, pixels."""
        return float(self.P0[0, 2] - self.P1[0, 2])

    @property
    def baseline(self):
        """Metres between the centres."""
        return float(-self.P1[0, 3] / self.P1[0, 0])


def rectify(cam0, cam1):
    """:class:`Rectification` of two :class:`sim.rig.Camera` of equal size (no distortion)."""
    import cv2

    if (cam0.width, cam0.height) != (cam1.width, cam1.height):
        raise InputError(f"cameras {cam0.name} {cam0.width}x{cam0.height} and {cam1.name} {cam1.width}x{cam1.height}: "
                         "expected the same image size")
    T_c1_c0 = cam1.T_cam_world @ cam0.T_world_cam
    R, t = T_c1_c0[:3, :3], T_c1_c0[:3, 3]
    if np.linalg.norm(t) < 1e-6:
        raise InputError(f"cameras {cam0.name} and {cam1.name}: the same centre; expected a baseline")
    size = (cam0.width, cam0.height)
    # no CALIB_ZERO_DISPARITY: the cameras converge on the bin, and zero disparity at infinity
    # would push the bin's disparities past the left image border (a band ~f*B/z wide lost)
    R0, R1, P0, P1, _, _, _ = cv2.stereoRectify(cam0.K, np.zeros(5), cam1.K, np.zeros(5), size, R, t.reshape(3, 1),
                                                flags=0, alpha=-1)
    if abs(P1[0, 3]) < 1e-9 or abs(P1[1, 3]) > 1e-6 * abs(P1[0, 3]):
        raise InputError(f"cameras {cam0.name} and {cam1.name}: expected a baseline mostly along the image rows")
    return Rectification(R0, R1, P0, P1, size)


def _warp(images, K, R, P, size):
    import cv2

    mx, my = cv2.initUndistortRectifyMap(K, np.zeros(5), R, P, size, cv2.CV_32FC1)
    return np.stack([cv2.remap(np.ascontiguousarray(i, dtype=np.float32), mx, my, cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=0.0) for i in images])


def _code8(images, top):
    """Log-brightness of (L, H, W) linear images as (H, W, 3) uint8 (channels: the lights)."""
    x = np.log1p(np.clip(images, 0, None) / (0.02 * top)) / np.log1p(1 / 0.02)
    img = np.round(np.clip(x, 0, 1) * 255).astype(np.uint8)
    img = np.moveaxis(img, 0, -1)
    if img.shape[-1] == 1:
        img = np.repeat(img, 3, axis=-1)
    return np.ascontiguousarray(img[..., :3])


def stereo_depth(images0, images1, cam0, cam1, *, z_range, block=5, uniqueness=10):
    """z-depth in camera 0's frame from the two cameras' images.

    Parameters
    ----------
    images0, images1 : (L, H, W) float
        Linear radiance of each camera, the same lights in the same order (L = 1 to 3).
    cam0, cam1 : sim.rig.Camera
    z_range : (2,) float
        Nearest and farthest z (metres, camera 0) to search.
    block : int
        Odd matching window, pixels.
    uniqueness : int
        SGBM's uniqueness ratio, percent.

    Returns
    -------
    depth : (H, W) float32
        Metres along camera 0's z; NaN where the matcher found nothing trustworthy.
    """

    I0, I1 = np.asarray(images0), np.asarray(images1)
    if I0.ndim != 3 or I0.shape != I1.shape or not 1 <= I0.shape[0] <= 3:
        raise InputError(f"images: shapes {I0.shape} and {I1.shape}; expected equal (L, H, W) with L = 1 to 3")
    if I0.shape[1:] != (cam0.height, cam0.width):
        raise InputError(f"images: {I0.shape[1:]} pixels; expected the cameras' {(cam0.height, cam0.width)}")
    if not (np.isfinite(I0).all() and np.isfinite(I1).all()):
        raise InputError("images: non-finite values; expected finite linear radiance")
    if not (np.issubdtype(I0.dtype, np.floating) and np.issubdtype(I1.dtype, np.floating)):
        raise InputError(f"images: dtypes {I0.dtype} and {I1.dtype}; expected linear float radiance")
    if (I0 < 0).any() or (I1 < 0).any():
        raise InputError("images: negative values; expected radiance >= 0")
    try:
        z_near, z_far = (float(z) for z in z_range)
    except (TypeError, ValueError):
        raise InputError(f"z_range: {z_range!r}; expected (near, far) metres") from None
    if not 0 < z_near < z_far:
        raise InputError(f"z_range: {z_range!r}; expected 0 < near < far metres")
    if not (isinstance(block, int) and block >= 1 and block % 2 == 1):
        raise InputError(f"block: {block!r}; expected an odd number of pixels")
    if not (isinstance(uniqueness, int) and 0 <= uniqueness <= 100):
        raise InputError(f"uniqueness: {uniqueness!r}; expected 0 to 100 percent")
    top = float(np.percentile(np.concatenate([I0.ravel(), I1.ravel()]), 99)) or 1.0
    return _match(I0, I1, cam0, cam1, lambda x: _code8(x, top), z_near, z_far, block, uniqueness)


def needle_stereo_depth(needle0, needle1, cam0, cam1, *, z_range, block=5, uniqueness=10):
    """z-depth in camera 0's frame from the two cameras' needle maps instead of their images.

    The same surface point has the same world-frame normal and the same albedo in both
    needle maps, so the images matched are ``(n_x, n_y)`` in the world frame and the albedo;
    pixels not solved are 0 in both (a shadow is the same surface in both cameras, since
    the lights are shared). Inside a planar face there is still nothing to match.
    ``benchmarks/results/maps.md`` compares it with :func:`stereo_depth`.

    Parameters
    ----------
    needle0, needle1 : vision.needle.NeedleMap
        Each in its own camera's frame.
    cam0, cam1, z_range, block, uniqueness
        As :func:`stereo_depth`.

    Returns
    -------
    depth : (H, W) float32
        As :func:`stereo_depth`.
    """
    def features(nm, cam):
        if nm.solved.shape != (cam.height, cam.width):
            raise InputError(f"needle map: {nm.solved.shape} pixels; expected camera {cam.name}'s "
                             f"{(cam.height, cam.width)}")
        nw = nm.normals.astype(np.float64) @ cam.T_world_cam[:3, :3].T
        f = np.stack([(nw[..., 0] + 1) / 2, (nw[..., 1] + 1) / 2, np.nan_to_num(nm.albedo) / 1.2])
        return np.where(nm.solved, f, 0.0)

    def code(x):
        return np.ascontiguousarray(np.moveaxis(np.round(np.clip(x, 0, 1) * 255).astype(np.uint8), 0, -1))

    z_near, z_far = (float(z) for z in z_range)
    if not 0 < z_near < z_far:
        raise InputError(f"z_range: {z_range!r}; expected 0 < near < far metres")
    return _match(features(needle0, cam0), features(needle1, cam1), cam0, cam1, code, z_near, z_far, block,
                  uniqueness)


def _match(I0, I1, cam0, cam1, code, z_near, z_far, block, uniqueness):
    """Rectify two (C, H, W) stacks, code them to 8 bits with ``code``, match, triangulate."""
    import cv2

    rect = rectify(cam0, cam1)
    if rect.baseline <= 0:
        raise InputError(f"cameras {cam0.name} and {cam1.name}: {cam1.name} is left of {cam0.name}; expected the "
                         "second camera to the right of the first (swap them)")
    size = rect.size
    r0 = code(_warp(I0, cam0.K, rect.R0, rect.P0, size))
    r1 = code(_warp(I1, cam1.K, rect.R1, rect.P1, size))
    z_range = (z_near, z_far)
    fb = rect.focal * rect.baseline
    d_min = int(np.floor((fb / z_far + rect.offset) / 16) * 16)
    n_disp = int(np.ceil((fb / z_near + rect.offset - d_min) / 16) * 16)
    if d_min < -size[0] or d_min + n_disp >= size[0]:
        raise InputError(f"z_range {z_range!r}: disparities {d_min} to {d_min + n_disp} px do not fit a "
                         f"{size[0]} px wide image; expected a farther or narrower depth range")
    sgbm = cv2.StereoSGBM_create(minDisparity=d_min, numDisparities=max(16, n_disp), blockSize=block,
                                 P1=8 * 3 * block * block, P2=32 * 3 * block * block, uniquenessRatio=uniqueness,
                                 speckleWindowSize=100, speckleRange=2, disp12MaxDiff=1,
                                 mode=cv2.STEREO_SGBM_MODE_SGBM)
    disp = sgbm.compute(r0, r1).astype(np.float32) / 16.0
    disp[disp < d_min] = np.nan
    disp -= rect.offset  # now f * baseline / z
    # every camera-0 pixel: its ray in the rectified frame, the disparity seen there, its z
    H, W = cam0.height, cam0.width
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(cam0.K).T  # camera 0, z = 1
    rr = rays @ rect.R0.T
    ur = rect.P0[0, 0] * rr[..., 0] / rr[..., 2] + rect.P0[0, 2]
    vr = rect.P0[1, 1] * rr[..., 1] / rr[..., 2] + rect.P0[1, 2]
    ui, vi = np.round(ur).astype(int), np.round(vr).astype(int)
    inside = (ui >= 0) & (ui < W) & (vi >= 0) & (vi < H)
    d = np.full((H, W), np.nan)
    d[inside] = disp[vi[inside], ui[inside]]
    with np.errstate(invalid="ignore", divide="ignore"):
        z_rect = fb / d  # depth along the rectified z of the point on this ray
        depth = z_rect / rr[..., 2]  # the same point's camera-0 z (rays have z = 1 there)
    depth[~((depth >= z_near * 0.9) & (depth <= z_far * 1.1))] = np.nan
    return depth.astype(np.float32)
