"""The renderer against known answers: Lambertian radiance, analytic normals and depth,
projections through K and T_cam_obj, shadows, visible fractions, seeded noise."""

import math

import numpy as np
import pytest
import trimesh

from sim.render import BIN_ID, NO_SURFACE, Material, Renderer, Surface, render_seed
from sim.rig import Camera, Light, Quality, build_rig, intrinsics, look_at

SMALL = Quality("test", 96, 72, 16, 3)


def camera(eye=(0.0, 0.0, 0.8), target=(0.0, 0.0, 0.0), size=(96, 72), fov=30.0, name="cam0"):
    return Camera(name, size[0], size[1], intrinsics(size[0], size[1], fov), look_at(eye, target))


def sun(zenith_deg, azimuth_deg=0.0, irradiance=1.0, name="light0"):
    z, a = math.radians(zenith_deg), math.radians(azimuth_deg)
    s = np.array([math.sin(z) * math.cos(a), math.sin(z) * math.sin(a), math.cos(z)])
    return Light(name, "directional", s, float(irradiance))


def flat(surface_id, mesh, albedo=0.5):
    tri = np.asarray(mesh.faces)
    v = np.asarray(mesh.vertices, dtype=np.float64)[tri.ravel()]
    n = np.repeat(np.asarray(mesh.face_normals, dtype=np.float64), 3, axis=0)
    return Surface(surface_id, v, np.arange(len(v)).reshape(-1, 3), n, Material("diffuse", albedo))


def plane(surface_id=BIN_ID, size=1.0, z=0.0, albedo=0.5, tilt_deg=0.0):
    m = trimesh.Trimesh(np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float) * size / 2,
                        [[0, 1, 2], [0, 2, 3]], process=False)
    m.apply_transform(trimesh.transformations.rotation_matrix(math.radians(tilt_deg), [0, 1, 0]))
    m.apply_translation([0, 0, z])
    return flat(surface_id, m, albedo)


def sphere(surface_id, centre, radius, albedo=0.8, subdivisions=4):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    v = np.asarray(m.vertices, dtype=np.float64)
    return Surface(surface_id, v + centre, np.asarray(m.faces), v / np.linalg.norm(v, axis=1, keepdims=True),
                   Material("diffuse", albedo))


@pytest.mark.parametrize("zenith, albedo, irradiance", [(0.0, 0.5, 1.0), (40.0, 0.3, 2.0), (65.0, 0.8, math.pi)])
def test_lambertian_plane_radiance_is_rho_e_cos_over_pi(zenith, albedo, irradiance):
    r = Renderer([plane(albedo=albedo)], [camera()], [sun(zenith, 30.0, irradiance)], SMALL)
    img = r.image(0, 0, seed=1)
    expected = albedo * irradiance * math.cos(math.radians(zenith)) / math.pi
    assert np.median(img) == pytest.approx(expected, rel=0.01)
    assert np.abs(img / expected - 1).max() < 0.01


def test_point_light_falls_off_with_distance_squared():
    s = np.array([0.0, 0.0, 1.0])
    light = Light("light0", "point", s, 2.0, position=s * 0.5)  # 2 W/m^2 at the origin
    r = Renderer([plane(albedo=0.5)], [camera()], [light], SMALL)
    img = r.image(0, 0, seed=1)
    assert img[36, 48] == pytest.approx(0.5 * 2.0 / math.pi, rel=0.01)  # the pixel nearest the origin
    # 10 cm off axis: irradiance falls as cos^3 of the angle at the light
    (uv,), _ = r.cameras[0].project([[0.1, 0.0, 0.0]])
    u, v = np.round(uv).astype(int)
    cos = 0.5 / math.hypot(0.5, 0.1)
    assert img[v, u] == pytest.approx(0.5 * 2.0 * cos**3 / math.pi, rel=0.02)


def test_sphere_normals_equal_the_analytic_normals():
    centre = np.array([0.03, -0.02, 0.05])
    r = Renderer([sphere(0, centre, 0.04), plane()], [camera(size=(160, 120))], [sun(30.0)], SMALL)
    gt = r.ground_truth(0)
    cam = r.cameras[0]
    mask = gt.instances == 0
    assert mask.sum() > 500
    v, u = np.nonzero(mask)
    rays = np.stack([u, v, np.ones_like(u)], axis=1) @ np.linalg.inv(cam.K).T
    p_cam = rays * gt.depth[mask][:, None]  # z-depth times (x/z, y/z, 1)
    c_cam = cam.T_cam_world[:3, :3] @ centre + cam.T_cam_world[:3, 3]
    analytic = (p_cam - c_cam) / np.linalg.norm(p_cam - c_cam, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", gt.normals[mask], analytic), -1, 1)))
    assert np.median(angle) < 0.2 and angle.max() < 1.0
    assert np.allclose(np.linalg.norm(gt.normals[mask], axis=1), 1.0, atol=1e-5)
    assert np.abs(np.linalg.norm(p_cam - c_cam, axis=1) - 0.04).max() < 2e-4  # hits lie on the sphere


def test_plane_depth_equals_the_analytic_depth():
    cam = camera(eye=(0.1, 0.05, 0.7), target=(0.0, 0.0, 0.0))
    r = Renderer([plane(tilt_deg=20.0, size=2.0)], [cam], [sun(10.0)], SMALL)
    gt = r.ground_truth(0)
    # the plane through the origin with normal n (world); in the camera frame n_c . X = d
    n = trimesh.transformations.rotation_matrix(math.radians(20.0), [0, 1, 0])[:3, :3] @ [0, 0, 1]
    n_c = cam.T_cam_world[:3, :3] @ n
    d = n_c @ cam.T_cam_world[:3, 3]  # n . (R p0 + t) with p0 = origin
    u, v = np.meshgrid(np.arange(cam.width), np.arange(cam.height))
    rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(cam.K).T
    depth = d / (rays @ n_c)
    assert np.isfinite(gt.depth).all()
    assert np.abs(gt.depth - depth).max() < 1e-5
    facing = n_c if n_c[2] < 0 else -n_c  # normals face the camera (negative z)
    assert np.allclose(gt.normals, np.broadcast_to(facing, gt.normals.shape), atol=1e-6)


def test_a_known_point_lands_on_its_pixel_in_the_rendered_image():
    # a lit square plate off-centre over a black floor, parallel to the image plane: its
    # image is a square whose brightness-weighted centroid in Mitsuba's image is the
    # projection of its centre through K (no mirror, no half-pixel offset)
    centre = np.array([0.06, 0.035, 0.02])
    cam = camera(size=(160, 120))
    square = plane(0, size=0.02, z=0.0, albedo=1.0)
    square = Surface(0, square.vertices + centre, square.faces, square.normals, square.material)
    r = Renderer([square, plane(albedo=0.0, z=-0.01)], [cam], [sun(0.0)], Quality("t", 160, 120, 64, 3))
    img = r.image(0, 0, seed=2)
    v, u = np.nonzero(img > 0)
    w = img[v, u]
    (uv,), _ = cam.project([centre])
    assert np.hypot(np.average(u, weights=w) - uv[0], np.average(v, weights=w) - uv[1]) < 0.05
    assert uv[0] > 100 and uv[1] < 50  # world +x is image right, world +y image up
    assert w.sum() / (1 / math.pi) == pytest.approx(((0.02 * cam.K[0, 0] / 0.78) ** 2), rel=0.01)  # its area in pixels
    gt = r.ground_truth(0)
    assert (img[gt.instances == 0] > 0).all()  # a pixel whose centre sees the plate is lit by it
    assert (gt.instances[img > 0.999 / math.pi] == 0).all()  # a fully covered pixel's centre sees it


@pytest.fixture(scope="module")
def pile():
    """Six holed blocks dropped and rendered at preview size: (recipe, renderer, truths, result)."""
    from scenes.library import load_part
    from scenes.recipe import PartCount, SceneRecipe
    from sim.drop import drop
    from sim.render import scene_surfaces

    recipe = SceneRecipe(parts=(PartCount("holed_block", 6),), seed=3)
    parts = {"holed_block": load_part("holed_block")}
    result = drop(recipe, parts=parts)
    cams, lights = build_rig(recipe.rig, "preview")
    r = Renderer(scene_surfaces(recipe, result.instances, parts), cams, lights, "preview")
    return recipe, r, [r.ground_truth(c) for c in range(2)], result, parts


def test_model_points_through_T_cam_obj_and_K_land_on_their_instance(pile):
    recipe, r, truths, result, parts = pile
    part = parts["holed_block"]
    points, tri = trimesh.sample.sample_surface(part.mesh, 4000, seed=5)
    normals = part.mesh.face_normals[tri]
    checked = 0
    for c, cam in enumerate(r.cameras):
        gt = truths[c]
        for k, inst in enumerate(result.instances):
            def match(T_world_obj):
                T_cam_obj = cam.T_cam_world @ T_world_obj
                p = points @ T_cam_obj[:3, :3].T + T_cam_obj[:3, 3]
                n = normals @ T_cam_obj[:3, :3].T
                uv = (p @ cam.K.T)[:, :2] / p[:, 2:3]
                px = np.round(uv).astype(int)
                ok = (px[:, 0] >= 0) & (px[:, 0] < cam.width) & (px[:, 1] >= 0) & (px[:, 1] < cam.height)
                ok &= n[:, 2] < -0.5  # faces the camera
                px, z = px[ok], p[ok, 2]
                seen = np.abs(gt.depth[px[:, 1], px[:, 0]] - z) < 5e-4  # the pixel sees the point itself
                return gt.instances[px[seen, 1], px[seen, 0]]
            hits = match(inst.T_world_obj)
            if len(hits) < 20:
                continue
            assert np.mean(hits == inst.id) > 0.97, (cam.name, inst.id)
            # negative control: another instance's pose does not land on this instance
            other = result.instances[(k + 1) % len(result.instances)]
            assert np.mean(match(other.T_world_obj) == inst.id) < 0.1
            checked += 1
    assert checked >= 8


def rasterise(tris, width, height):
    """``(H, W) bool``: pixel centres (integer coordinates) inside any of ``tris`` ((T, 3, 2))."""
    mask = np.zeros((height, width), dtype=bool)
    for t in tris:
        u0, v0 = np.maximum(np.ceil(t.min(axis=0)).astype(int), 0)
        u1, v1 = np.minimum(np.floor(t.max(axis=0)).astype(int), [width - 1, height - 1])
        if u1 < u0 or v1 < v0:
            continue
        v, u = np.mgrid[v0:v1 + 1, u0:u1 + 1]
        p = np.stack([u, v], axis=-1).astype(np.float64)
        d = [t[(k + 1) % 3] - t[k] for k in range(3)]
        e = [d[k][0] * (p[..., 1] - t[k][1]) - d[k][1] * (p[..., 0] - t[k][0]) for k in range(3)]  # 2D cross
        inside = ((e[0] >= 0) & (e[1] >= 0) & (e[2] >= 0)) | ((e[0] <= 0) & (e[1] <= 0) & (e[2] <= 0))
        mask[v0:v1 + 1, u0:u1 + 1] |= inside
    return mask


def test_silhouettes_match_a_rasterisation_of_the_projected_mesh(pile):
    recipe, r, truths, result, parts = pile
    mesh = parts["holed_block"].mesh
    checked = 0
    for c, (cam, gt) in enumerate(zip(r.cameras, truths)):
        assert (gt.visible_pixels <= gt.silhouette_pixels).all()
        assert set(np.unique(gt.instances)) <= set(range(len(result.instances))) | {BIN_ID, NO_SURFACE}
        for inst in result.instances:
            # an independent silhouette: the projected triangles' pixel centres, in numpy
            uv, _ = cam.project(mesh.vertices @ inst.T_world_obj[:3, :3].T + inst.T_world_obj[:3, 3])
            area = int(rasterise(uv[np.asarray(mesh.faces)], cam.width, cam.height).sum())
            assert abs(gt.silhouette_pixels[inst.id] - area) <= max(2, 0.01 * area), (c, inst.id)
            checked += area > 100
    assert checked >= 8


def test_half_covered_plate_is_half_visible():
    cam = camera(size=(120, 90))
    lower = plane(0, size=0.1, z=0.0)
    upper = Surface(1, lower.vertices * [0.5, 1, 1] + [-0.025, 0, 0.05], lower.faces, lower.normals,
                    lower.material)  # covers x in [-0.05, 0], 5 cm above the lower plate
    r = Renderer([lower, upper], [cam], [sun(0.0)], Quality("t", 120, 90, 4, 3))
    gt = r.ground_truth(0)
    frac = gt.visible_fraction
    assert frac[1] == 1.0
    assert frac[0] == pytest.approx(0.5, abs=0.03)
    assert gt.silhouette_pixels[0] > 500


def test_lit_mask_follows_cast_shadows():
    box = trimesh.creation.box(extents=(0.04, 0.04, 0.1))
    box.apply_translation([0, 0, 0.05])
    light = sun(45.0, 0.0)  # from +x: the shadow falls towards -x
    cam = camera(size=(160, 120), fov=40)
    r = Renderer([flat(0, box), plane()], [cam], [light], Quality("t", 160, 120, 64, 3))
    gt = r.ground_truth(0)
    img = r.image(0, 0, seed=3)
    (shadowed, sunny), _ = cam.project([[-0.06, 0.0, 0.0], [0.06, 0.0, 0.0]])
    for (u, v), lit in ((shadowed, False), (sunny, True)):
        assert gt.lit[0, int(round(v)), int(round(u))] == lit
    vs, us = np.round(shadowed[::-1]).astype(int)
    vl, ul = np.round(sunny[::-1]).astype(int)
    assert img[vs, us] < 0.05 * img[vl, ul]  # nothing lit faces the shadowed floor point
    # interreflection: the floor beside the box's lit face gets light from it as well
    direct = 0.5 * math.cos(math.radians(45.0)) / math.pi
    (near,), _ = cam.project([[0.026, 0.0, 0.0]])
    vn, un = np.round(near[::-1]).astype(int)
    assert img[vn, un] > 1.12 * direct
    assert img[vl, ul] == pytest.approx(direct, rel=0.08)


def test_same_seed_is_bitwise_equal_and_seeds_give_independent_noise(pile):
    recipe, r, truths, result, parts = pile
    seeds = [render_seed(recipe.seed, c, l) for c in range(2) for l in range(3)]
    assert len(set(seeds)) == 6
    a = r.image(0, 0, seeds[0])
    assert np.array_equal(a, r.image(0, 0, seeds[0]))
    b, c, d = (r.image(0, 0, s) for s in seeds[1:4])
    noise1, noise2 = (a - b).ravel(), (c - d).ravel()
    assert noise1.std() > 0
    assert abs(np.corrcoef(noise1, noise2)[0, 1]) < 0.1


def test_multi_pass_images_are_reproducible_and_less_noisy(pile):
    recipe, r, truths, result, parts = pile
    surfaces, cams, lights = r.surfaces, r.cameras, r.lights
    one = Renderer(surfaces, cams, lights, Quality("mj", 160, 120, 16, 3, "multijitter"))
    two = Renderer(surfaces, cams, lights, Quality("mj2", 160, 120, 16, 3, "multijitter", passes=2))
    a, b = two.image(0, 1, 5), two.image(0, 1, 5)
    assert np.array_equal(a, b)
    mask = truths[0].lit[1] & (truths[0].instances >= 0)
    noise1 = np.median(np.abs(one.image(0, 1, 5) - one.image(0, 1, 6))[mask])
    noise2 = np.median(np.abs(a - two.image(0, 1, 6))[mask])
    assert 0.3 < noise2 / noise1 < 0.85  # two independent passes: about 1/sqrt(2) of one pass's noise or less


@pytest.mark.parametrize("kwargs, message", [
    ({"spp": 36}, "spp 36; expected a power of 4"),
    ({"spp": 32}, "spp 32; expected a power of 4"),
    ({"sampler": "sobol"}, "sampler 'sobol'; expected one of"),
    ({"passes": 0}, "passes 0; expected a positive integer"),
])
def test_quality_refuses_what_would_round_or_break_determinism(kwargs, message):
    from scenes.errors import InputError

    with pytest.raises(InputError, match=message):
        Quality(**{"name": "q", "width": 64, "height": 48, "spp": 16, "max_depth": 3, **kwargs})


def test_images_are_bitwise_equal_across_processes(pile, tmp_path):
    import hashlib
    import subprocess
    import sys

    recipe, r, truths, result, parts = pile
    here = hashlib.sha256(r.image(1, 2, render_seed(recipe.seed, 1, 2)).tobytes()).hexdigest()
    script = (
        "import hashlib\n"
        "from scenes.library import load_part\n"
        "from scenes.recipe import PartCount, SceneRecipe\n"
        "from sim.drop import drop\n"
        "from sim.render import Renderer, render_seed, scene_surfaces\n"
        "from sim.rig import build_rig\n"
        "recipe = SceneRecipe(parts=(PartCount('holed_block', 6),), seed=3)\n"
        "parts = {'holed_block': load_part('holed_block')}\n"
        "result = drop(recipe, parts=parts)\n"
        "cams, lights = build_rig(recipe.rig, 'preview')\n"
        "r = Renderer(scene_surfaces(recipe, result.instances, parts), cams, lights, 'preview')\n"
        "print('SHA', hashlib.sha256(r.image(1, 2, render_seed(3, 1, 2)).tobytes()).hexdigest())\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert f"SHA {here}" in out.stdout


def test_instance_ids_do_not_depend_on_surface_order():
    cam = camera(size=(96, 72))
    a, b = sphere(7, np.array([-0.05, 0, 0.02]), 0.02), sphere(3, np.array([0.05, 0, 0.02]), 0.02)
    for surfaces in ([a, b, plane()], [plane(), b, a]):
        gt = Renderer(surfaces, [cam], [sun(0.0)], SMALL).ground_truth(0)
        (ua, va), (ub, vb) = cam.project([[-0.05, 0, 0.04], [0.05, 0, 0.04]])[0]
        assert gt.instances[int(round(va)), int(round(ua))] == 7
        assert gt.instances[int(round(vb)), int(round(ub))] == 3
        assert gt.instances[0, 0] == BIN_ID


def test_a_camera_with_an_offset_principal_point_is_refused():
    from scenes.errors import InputError

    cam = camera()
    K = cam.K.copy()
    K[0, 2] += 5
    with pytest.raises(InputError, match="centred principal point"):
        Renderer([plane()], [Camera("odd", cam.width, cam.height, K, cam.T_world_cam)], [sun(0.0)], SMALL)


def test_rough_aluminium_reflects_towards_the_mirror_direction():
    metal = plane(albedo=0.5)
    metal = Surface(metal.id, metal.vertices, metal.faces, metal.normals, Material("roughconductor", roughness=0.1))
    cam = camera(size=(96, 72), fov=60)
    r = Renderer([metal], [cam], [sun(0.0, 0.0, 1.0)], SMALL)  # light straight down, camera straight down
    img = r.image(0, 0, seed=1)
    assert np.isfinite(img).all() and (img >= 0).all()
    assert img[36, 48] > 3 * 0.5 / math.pi  # the highlight below the camera outshines a white diffuse face
    assert img[36, 48] > 5 * img[0, 0]  # and fades off the mirror direction


def test_point_light_rig_renders_and_shadows():
    from scenes.recipe import PartCount, RigSpec, SceneRecipe
    from sim.scene_folder import render_scene

    recipe = SceneRecipe(parts=(PartCount("holed_block", 3),), seed=4, rig=RigSpec(light_kind="point"))
    scene = render_scene(recipe, "preview")
    assert all(light.kind == "point" for light in scene.lights)
    for c, truth in enumerate(scene.truths):
        for l in range(3):
            lit = truth.lit[l] & (truth.instances >= 0)
            assert lit.any()
            # lit part pixels are brighter than unlit ones
            unlit = ~truth.lit[l] & (truth.instances >= 0)
            assert np.median(scene.images[c, l][lit]) > 3 * np.median(scene.images[c, l][unlit])


def test_duplicate_instance_ids_are_refused():
    from scenes.errors import InputError

    a = sphere(1, np.zeros(3), 0.02)
    with pytest.raises(InputError, match="expected each part instance's id once"):
        Renderer([a, a, plane()], [camera()], [sun(0.0)], SMALL)
