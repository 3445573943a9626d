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
