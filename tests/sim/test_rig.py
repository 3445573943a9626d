"""Cameras and lights: OpenCV frames, intrinsics, the default rig, JSON round trips."""

import math

import numpy as np
import pytest

from scenes.errors import InputError
from scenes.recipe import RigSpec, SceneRecipe
from sim.rig import Camera, Light, build_rig, intrinsics, look_at, quality


def test_look_at_down_gives_opencv_axes():
    T = look_at((0, 0, 1), (0, 0, 0))
    assert np.allclose(T[:3, 0], [1, 0, 0])  # x: image right = world +x
    assert np.allclose(T[:3, 1], [0, -1, 0])  # y: image down = world -y
    assert np.allclose(T[:3, 2], [0, 0, -1])  # z: forward, down
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)
    with pytest.raises(InputError, match="looks along its up vector"):
        look_at((0, 0, 1), (0, 0, 0), up=(0, 0, 1))


def test_projection_of_known_points():
    cam = Camera("c", 640, 480, intrinsics(640, 480, 60.0), look_at((0, 0, 1), (0, 0, 0)))
    f = 320 / math.tan(math.radians(30))
    uv, z = cam.project([[0, 0, 0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.5]])
    assert np.allclose(uv[0], [319.5, 239.5]) and z[0] == pytest.approx(1.0)
    assert np.allclose(uv[1], [319.5 + 0.1 * f, 239.5])
    assert np.allclose(uv[2], [319.5, 239.5 - 0.1 * f / 0.5]) and z[2] == pytest.approx(0.5)
    # the pixel rays go back through the same pixels
    origin, dirs, z_per_m = cam.pixel_rays()
    k = 100 * 640 + 17
    p = origin + dirs[k] * 0.7
    (uv,), (z,) = cam.project([p])
    assert np.allclose(uv, [17, 100])
    assert z_per_m[k] == pytest.approx(z / 0.7)


def test_default_rig():
    spec = RigSpec()
    cams, lights = build_rig(spec, "default")
    assert [c.name for c in cams] == ["cam0", "cam1"] and (cams[0].width, cams[0].height) == (640, 480)
    assert np.linalg.norm(cams[0].centre - cams[1].centre) == pytest.approx(0.10)
    for cam in cams:
        assert cam.centre[2] == pytest.approx(0.85)
        (uv,), _ = cam.project([[0, 0, 0]])
        assert np.allclose(uv, [319.5, 239.5])  # both look at the floor centre
    for light, azimuth in zip(lights, (0, 120, 240)):
        assert light.kind == "directional" and np.linalg.norm(light.direction) == pytest.approx(1)
        assert math.degrees(math.acos(light.direction[2])) == pytest.approx(40)
        assert math.degrees(math.atan2(light.direction[1], light.direction[0])) % 360 == pytest.approx(azimuth)
    # a point-light rig puts the lights at the given distance, irradiance kept at the centre
    _, points = build_rig(RigSpec(light_kind="point", light_distance=1.5), "preview")
    assert np.linalg.norm(points[0].position) == pytest.approx(1.5)
    assert points[0].intensity == pytest.approx(math.pi * 1.5**2)


def test_camera_and_light_round_trip_json():
    cams, lights = build_rig(RigSpec(), "preview")
    c = Camera.from_dict(cams[1].to_dict())
    assert np.array_equal(c.K, cams[1].K) and np.array_equal(c.T_world_cam, cams[1].T_world_cam)
    l = Light.from_dict(lights[2].to_dict())
    assert np.array_equal(l.direction, lights[2].direction) and l.irradiance == lights[2].irradiance
    with pytest.raises(InputError, match="camera"):
        Camera.from_dict({"name": "x"})
    with pytest.raises(InputError, match="expected a unit 3-vector"):
        Light.from_dict({**lights[0].to_dict(), "direction": [0, 0, 2]})


@pytest.mark.parametrize("rig, message", [
    ({"light_kind": "laser"}, "recipe.rig.light_kind: 'laser'; expected one of directional, point"),
    ({"light_zenith_deg": 95}, "recipe.rig.light_zenith_deg: 95.0; expected 0 to 80 deg"),
    ({"camera_height": 0.12}, "recipe.rig.camera_height: 0.12 m; expected at least 5 cm above"),
    ({"light_azimuths_deg": [0, 120]}, "recipe.rig.light_azimuths_deg"),
    ({"fov": 30}, "unknown key 'fov'"),
    ({"light_zenith_deg": 0}, "nearly coplanar"),
    ({"light_azimuths_deg": [0, 0, 240]}, "nearly coplanar"),
])
def test_bad_rigs_are_refused_by_field(rig, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
        SceneRecipe.from_dict({"rig": rig})


def test_unknown_quality_is_refused():
    assert quality("preview").width == 160
    with pytest.raises(InputError, match="--quality 'ultra'; expected one of preview, fast, default, high"):
        quality("ultra")
