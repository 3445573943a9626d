"""Stereo depth: rectification of the rig, a synthetic pair with known disparity, bad input."""

import numpy as np
import pytest

from scenes.errors import InputError
from scenes.recipe import RigSpec
from sim.rig import Camera, build_rig, intrinsics, look_at
from vision.stereo import rectify, stereo_depth


def parallel_pair(width=200, height=150, fov=40.0, baseline=0.1, height_m=1.0):
    K = intrinsics(width, height, fov)
    cams = [Camera(f"cam{i}", width, height, K, look_at((x, 0.0, height_m), (x, 0.0, 0.0)))
            for i, x in enumerate((-baseline / 2, baseline / 2))]
    return cams, K[0, 0]


def test_rectifying_the_default_rig_aligns_rows():
    cams, _ = build_rig(RigSpec(), "default")
    rect = rectify(*cams)
    assert rect.baseline == pytest.approx(0.10, rel=1e-6)
    # a world point lands on the same rectified row in both cameras
    p = np.array([0.05, -0.03, 0.02])
    rows = []
    for cam, R, P in ((cams[0], rect.R0, rect.P0), (cams[1], rect.R1, rect.P1)):
        x = R @ (cam.T_cam_world[:3, :3] @ p + cam.T_cam_world[:3, 3])
        rows.append(P[1, 1] * x[1] / x[2] + P[1, 2])
    assert rows[0] == pytest.approx(rows[1], abs=1e-6)


def test_a_textured_plane_with_known_disparity_gives_its_depth():
    (cam0, cam1), f = parallel_pair()
    rng = np.random.default_rng(4)
    import cv2

    texture = cv2.GaussianBlur(rng.random((3, 150, 260)).astype(np.float32).transpose(1, 2, 0), (0, 0), 1.5)
    texture = texture.transpose(2, 0, 1) + 0.05
    z = 1.0  # a fronto-parallel plane 1 m away: disparity f * B / z
    d = f * 0.1 / z
    shift = int(round(d))
    z = f * 0.1 / shift  # make the disparity a whole number of pixels
    left = texture[:, :, 30:230]
    right = texture[:, :, 30 + shift:230 + shift]  # the right camera sees the scene shifted left
    depth = stereo_depth(left, right, cam0, cam1, z_range=(0.5, 2.0))
    inner = depth[20:-20, 60:-20]
    assert np.isfinite(inner).mean() > 0.95
    assert np.nanmedian(np.abs(inner - z)) < 0.002


def test_bad_inputs_are_refused():
    (cam0, cam1), _ = parallel_pair()
    img = np.zeros((3, 150, 200))
    with pytest.raises(InputError, match="expected equal"):
        stereo_depth(img, img[:2], cam0, cam1, z_range=(0.5, 2))
    with pytest.raises(InputError, match="expected the cameras'"):
        stereo_depth(img[:, :10], img[:, :10], cam0, cam1, z_range=(0.5, 2))
    with pytest.raises(InputError, match="expected 0 < near < far"):
        stereo_depth(img, img, cam0, cam1, z_range=(2, 0.5))
    with pytest.raises(InputError, match="the same centre"):
        stereo_depth(img, img, cam0, cam0, z_range=(0.5, 2))


def textured_plane_images(cam, normal, point, size=3):
    """Images of an infinite textured plane (n . X = n . point, world frame) seen by ``cam``,
    ray-cast analytically: a smooth procedural texture of the plane's own coordinates, one
    pattern per light. Returns (images (3, H, W), depth (H, W) z in the camera frame)."""
    origin, dirs, z_per_m = cam.pixel_rays()
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    t = ((np.asarray(point) - origin) @ n) / (dirs @ n)
    X = origin + dirs * t[:, None]
    a = np.cross(n, [0, 1, 0]) if abs(n[1]) < 0.9 else np.cross(n, [1, 0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    s, q = X @ a, X @ b  # metres along the plane
    images = []
    for k in range(size):
        f1, f2 = 90.0 + 40 * k, 130.0 - 25 * k
        img = 0.4 + 0.15 * np.sin(f1 * s + 1.3 * k) * np.cos(f2 * q) + 0.1 * np.sin(57 * s + 83 * q + k)
        images.append(img.reshape(cam.height, cam.width))
    return np.stack(images).astype(np.float32), (t * z_per_m).reshape(cam.height, cam.width)


@pytest.mark.parametrize("normal, limit", [((0.0, 0.0, 1.0), 0.0005), ((0.2, -0.1, 1.0), 0.003)])
def test_the_converging_default_rig_gives_a_planes_depth(normal, limit):
    # block matching assumes fronto-parallel patches: a plane tilted 13 deg comes out ~1.5 mm off
    cams, _ = build_rig(RigSpec(), "default")
    (i0, truth), (i1, _) = (textured_plane_images(c, normal, (0.0, 0.0, 0.05)) for c in cams)
    depth = stereo_depth(i0, i1, *cams, z_range=(0.6, 1.0))
    ok = np.isfinite(depth)
    assert ok[40:-40, 120:-40].mean() > 0.9
    assert np.median(np.abs(depth[ok] - truth[ok])) < limit


def test_swapped_cameras_and_impossible_ranges_are_refused():
    cams, _ = build_rig(RigSpec(), "default")
    (i0, _), (i1, _) = (textured_plane_images(c, (0, 0, 1.0), (0.0, 0.0, 0.05)) for c in cams)
    with pytest.raises(InputError, match="expected the second camera to the right of the first"):
        stereo_depth(i1, i0, cams[1], cams[0], z_range=(0.6, 1.0))
    with pytest.raises(InputError, match="do not fit a 640 px wide image"):
        stereo_depth(i0, i1, *cams, z_range=(0.01, 1.0))


def test_needle_maps_with_known_disparity_give_the_depth():
    from vision.needle import NeedleMap
    from vision.stereo import needle_stereo_depth
    import cv2

    (cam0, cam1), f = parallel_pair()
    rng = np.random.default_rng(7)
    field = cv2.GaussianBlur(rng.random((150, 260, 3)).astype(np.float32), (0, 0), 1.5) - 0.5
    normals = np.dstack([field[..., 0], field[..., 1], -np.ones((150, 260))]).astype(np.float64)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)  # a fronto-parallel plane with a relief
    albedo = 0.5 + field[..., 2]
    shift = int(round(f * 0.1 / 1.0))
    z = f * 0.1 / shift

    def needle(x0):
        n = normals[:, x0:x0 + 200].astype(np.float32)
        return NeedleMap(n, albedo[:, x0:x0 + 200].astype(np.float32), np.ones((150, 200), bool))

    depth = needle_stereo_depth(needle(30), needle(30 + shift), cam0, cam1, z_range=(0.5, 2.0))
    inner = depth[20:-20, 60:-20]
    assert np.isfinite(inner).mean() > 0.95
    assert np.nanmedian(np.abs(inner - z)) < 0.002
    with pytest.raises(InputError, match="needle map: "):
        needle_stereo_depth(needle(30), NeedleMap(normals[:10], albedo[:10], np.ones((10, 260), bool)), cam0, cam1,
                            z_range=(0.5, 2.0))
