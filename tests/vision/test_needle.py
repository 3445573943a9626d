"""Photometric stereo against rendered shapes with known normals, and its input checks."""

import math

import numpy as np
import pytest

from scenes.errors import InputError
from sim.render import Renderer
from sim.rig import Quality, build_rig
from scenes.recipe import RigSpec
from vision.needle import angular_error_deg, photometric_stereo
from tests.sim.test_render import camera, plane, sphere

QUALITY = Quality("t", 160, 120, 64, 3)


def rig_lights():
    _, lights = build_rig(RigSpec(), "preview")
    return lights


def solve(surfaces, cam):
    """(needle map, ground truth, well lit): well lit = every light reaches the pixel at
    under 80 deg incidence, clear of the solver's 85 deg limit."""
    lights = rig_lights()
    r = Renderer(surfaces, [cam], lights, QUALITY)
    images = np.stack([r.image(0, l, seed=10 + l) for l in range(3)])
    S = np.array([cam.T_cam_world[:3, :3] @ l.direction for l in lights])
    gt = r.ground_truth(0)
    well_lit = gt.lit.all(axis=0) & (gt.normals @ S.T >= math.cos(math.radians(80.0))).all(axis=-1)
    # nothing here is lit by interreflection (black floor), so a low threshold is safe
    return photometric_stereo(images, S, [l.irradiance for l in lights], min_radiance=0.02), gt, well_lit


@pytest.mark.parametrize("albedo", [0.3, 0.8])
def test_sphere_normals_and_albedo_are_recovered(albedo):
    cam = camera(size=(160, 120))
    nm, gt, well_lit = solve([sphere(0, np.array([0.01, -0.01, 0.04]), 0.04, albedo=albedo), plane(albedo=0.0)],
                             cam)
    lit = well_lit & (gt.instances == 0)
    assert lit.sum() > 300
    assert nm.solved[lit].mean() > 0.98
    err = angular_error_deg(nm.normals[lit & nm.solved], gt.normals[lit & nm.solved])
    assert np.median(err) < 1.0 and np.percentile(err, 90) < 1.0
    assert np.median(nm.albedo[lit & nm.solved]) == pytest.approx(albedo, rel=0.01)
    # the black floor and the sphere's shadowed side are not solved
    assert not nm.solved[gt.instances != 0].any()
    assert not nm.solved[~gt.lit.all(axis=0)].any()


def test_tilted_plane_normal_is_recovered():
    cam = camera(size=(96, 72))
    nm, gt, _ = solve([plane(tilt_deg=25.0, size=1.0, albedo=0.5)], cam)
    assert nm.solved.mean() > 0.99
    err = angular_error_deg(nm.normals[nm.solved], gt.normals[nm.solved])
    assert err.max() < 1.0
    assert np.allclose(nm.albedo[nm.solved], 0.5, rtol=0.01)


@pytest.mark.parametrize("images, dirs, irradiance, message", [
    (np.zeros((2, 4, 4)), np.eye(3), [1, 1, 1], r"images: shape \(2, 4, 4\); expected \(3, H, W\)"),
    (np.zeros((3, 4, 4), np.uint8), np.eye(3), [1, 1, 1], "images: dtype uint8; expected linear float"),
    (np.full((3, 4, 4), np.nan), np.eye(3), [1, 1, 1], "images: 48 non-finite values"),
    (-np.ones((3, 4, 4)), np.eye(3), [1, 1, 1], "images: 48 negative values"),
    (np.zeros((3, 4, 4)), np.eye(3)[:2], [1, 1, 1], r"light_dirs: shape \(2, 3\); expected \(3, 3\)"),
    (np.zeros((3, 4, 4)), np.eye(3) * 2, [1, 1, 1], "light_dirs: .*expected finite unit vectors"),
    (np.zeros((3, 4, 4)), np.eye(3), [1, 0, 1], "irradiance: .*expected 3 positive W/m\\^2"),
    (np.zeros((3, 4, 4)), [[1, 0, 0], [1, 0, 0], [0, 0, 1]], [1, 1, 1], "expected three independent directions"),
])
def test_bad_inputs_are_refused(images, dirs, irradiance, message):
    with pytest.raises(InputError, match=message):
        photometric_stereo(images, dirs, irradiance)


def test_synthetic_lambertian_pixels_are_exact():
    rng = np.random.default_rng(3)
    n = rng.normal(size=(50, 3))
    n[:, 2] = -np.abs(n[:, 2]) - 1.0  # towards the camera
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    S = np.array([[math.sin(0.7) * math.cos(a), math.sin(0.7) * math.sin(a), -math.cos(0.7)]
                  for a in (0, 2.1, 4.2)])
    E = np.array([1.0, 2.0, 3.0])
    rho = rng.uniform(0.2, 0.9, size=50)
    images = (rho * E[:, None] / math.pi * np.clip(S @ n.T, 0, None)).reshape(3, 5, 10)
    nm = photometric_stereo(images, S, E, min_radiance=1e-6, max_incidence_deg=89.9)
    lit = (S @ n.T > np.cos(np.radians(89.9))).all(axis=0).reshape(5, 10)
    assert np.array_equal(nm.solved, lit)
    assert np.allclose(nm.normals[lit], n.reshape(5, 10, 3)[lit], atol=1e-6)
    assert np.allclose(nm.albedo[lit], rho.reshape(5, 10)[lit], atol=1e-6)
