"""Rendering a settled pile with Mitsuba 3: one linear image per camera and light, and exact
per-pixel ground truth.

Images. Mitsuba's ``path`` integrator (``max_depth`` >= 3: cast shadows and one or more
interreflections between parts and bin walls are real), one emitter per image, a box pixel
filter (a pixel integrates its own square only, so it lines up with the ground truth),
monochrome radiance in W/(m^2 sr) kept linear as float32. Every image gets its own sampler
seed, :func:`render_seed`, so noise is independent between images and identical between
runs. Russian roulette starts at depth 2 (:data:`RR_DEPTH`): at ``max_depth`` 3 the path
integrator's last ray only looks for emitters it could hit, and delta lights cannot be hit,
so rouletting it costs no light and saves 25% of the time (measured: same median noise);
at ``max_depth`` 4 (``high``) it also roulettes the second bounce.

Meshes. Each part instance is its own Mitsuba mesh in world coordinates (never Mitsuba
instancing, whose hits report the shared inner shape). Vertices are split along the part's
CAD faces (``scenes.faces``) and normals averaged within a face only: planes shade flat,
cylinders and spheres smooth, and no normal is smoothed across a sharp edge.

Ground truth comes from a pixel-centre ray cast through the same Mitsuba scene: z-depth,
shading normals in the camera frame, the instance hit (mapped back through the shape ids we
gave, never Mitsuba's registry order), and whether each light reaches the surface point
(its unshadowed, front-facing visibility). An instance's visible fraction is its visible
pixels over the pixels of its silhouette cast against the instance alone.
"""

import functools
import logging
from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError
from sim.backend import mitsuba
from sim.rig import mitsuba_to_world, quality

log = logging.getLogger(__name__)

NO_SURFACE = -1  # instance map: the ray hit nothing
BIN_ID = -2  # instance map: the bin or the ground around it
GROUND_SIZE = 2.0  # m, side of the ground square under the bin
RR_DEPTH = 2  # see the module docstring: at max_depth 3 it only cuts a ray that cannot add light


@dataclass(frozen=True)
class Material:
    """``diffuse`` (Lambertian, reflectance ``albedo``) or ``roughconductor`` (aluminium, GGX
    ``roughness``)."""

    kind: str = "diffuse"
    albedo: float = 0.6
    roughness: float = 0.2

    def to_mitsuba(self):
        if self.kind == "diffuse":
            return {"type": "diffuse", "reflectance": {"type": "uniform", "value": float(self.albedo)}}
        if self.kind == "roughconductor":
            return {"type": "roughconductor", "material": "Al", "distribution": "ggx", "alpha": float(self.roughness)}
        raise InputError(f"material {self.kind!r}; expected diffuse or roughconductor")


@dataclass(frozen=True, eq=False)
class Surface:
    """A triangle mesh placed in the world, with the id the instance map reports for it.

    Attributes
    ----------
    id : int
        Instance id (>= 0) or :data:`BIN_ID`.
    vertices : (V, 3) float64, world, metres.
    faces : (F, 3) int64, counter-clockwise seen from outside.
    normals : (V, 3) float64, unit shading normals, world frame.
    material : Material
    """

    id: int
    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    material: Material


@functools.lru_cache(maxsize=64)
def shading_mesh(part):
    """A part's mesh with vertices split along its CAD faces and per-face smooth normals.

    Returns
    -------
    vertices : (V, 3) float64, object frame, metres.
    faces : (F, 3) int64
    normals : (V, 3) float64, unit.
    """
    mesh = part.mesh
    tri = np.asarray(mesh.faces)
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    area_normals = np.cross(verts[tri[:, 1]] - verts[tri[:, 0]], verts[tri[:, 2]] - verts[tri[:, 0]])
    keys = np.stack([np.broadcast_to(np.asarray(part.face_ids)[:, None], tri.shape).ravel(), tri.ravel()], axis=1)
    uniq, corner_to_new = np.unique(keys, axis=0, return_inverse=True)
    corner_to_new = corner_to_new.ravel()
    normals = np.zeros((len(uniq), 3))
    np.add.at(normals, corner_to_new, np.repeat(area_normals, 3, axis=0))
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    return verts[uniq[:, 1]], corner_to_new.reshape(-1, 3).astype(np.int64), normals


def part_surface(part, T_world_obj, instance_id, material):
    """:class:`Surface` of one part instance at ``T_world_obj`` ((4, 4) float64)."""
    v, f, n = shading_mesh(part)
    T = np.asarray(T_world_obj, dtype=np.float64)
    return Surface(int(instance_id), v @ T[:3, :3].T + T[:3, 3], f, n @ T[:3, :3].T, material)


def bin_surfaces(bin_spec, rig_spec):
    """The bin (floor and walls, as the physics builds them) and the ground around it."""
    import trimesh

    from sim.physics import FLOOR_THICKNESS

    lx, ly, h = bin_spec.inner_size
    t = bin_spec.wall_thickness
    floor = max(t, FLOOR_THICKNESS)
    boxes = [
        ((lx + 2 * t, ly + 2 * t, floor), (0, 0, -floor / 2)),
        ((t, ly + 2 * t, h), (lx / 2 + t / 2, 0, h / 2)),
        ((t, ly + 2 * t, h), (-lx / 2 - t / 2, 0, h / 2)),
        ((lx, t, h), (0, ly / 2 + t / 2, h / 2)),
        ((lx, t, h), (0, -ly / 2 - t / 2, h / 2)),
    ]
    surfaces = []
    for size, centre in boxes:
        box = trimesh.creation.box(extents=size)
        box.apply_translation(centre)
        surfaces.append(_flat_surface(BIN_ID, box, Material("diffuse", rig_spec.bin_albedo)))
    ground = trimesh.Trimesh(
        vertices=np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64) * GROUND_SIZE / 2
        + [0, 0, -floor],
        faces=[[0, 1, 2], [0, 2, 3]], process=False)
    surfaces.append(_flat_surface(BIN_ID, ground, Material("diffuse", rig_spec.ground_albedo)))
    return surfaces


def _flat_surface(surface_id, mesh, material):
    tri = np.asarray(mesh.faces)
    v = np.asarray(mesh.vertices, dtype=np.float64)[tri.ravel()]
    n = np.repeat(np.asarray(mesh.face_normals, dtype=np.float64), 3, axis=0)
    return Surface(surface_id, v, np.arange(len(v)).reshape(-1, 3), n, material)


def scene_surfaces(recipe, instances, parts):
    """Every surface of a settled scene: its part instances, then the bin and ground.

    Parameters
    ----------
    recipe : scenes.recipe.SceneRecipe
    instances : sequence of sim.drop.Instance
    parts : dict of str -> scenes.part.Part
    """
    materials = {pc.part: Material(pc.material, pc.albedo, pc.roughness) for pc in recipe.parts}
    out = [part_surface(parts[i.part], i.T_world_obj, i.id, materials[i.part]) for i in instances]
    return out + bin_surfaces(recipe.bin, recipe.rig)


def render_seed(scene_seed, camera_index, light_index):
    """Mitsuba's sampler seed (uint32) for one image: independent per camera and light."""
    state = np.random.SeedSequence([int(scene_seed), int(camera_index), int(light_index), 0x6d69]).generate_state(1)
    return int(state[0])


@dataclass(frozen=True, eq=False)
class CameraTruth:
    """Exact per-pixel ground truth of one camera.

    Attributes
    ----------
    depth : (H, W) float32
        Metres along the camera z axis; NaN where no surface.
    normals : (H, W, 3) float32
        Unit shading normals (those the renderer shades with), camera frame, turned to the
        camera's side of the surface; at the silhouette of a smooth face an interpolated
        normal can point a few degrees away from the camera. 0 where no surface.
    instances : (H, W) int32
        Instance id, :data:`BIN_ID` for bin and ground, :data:`NO_SURFACE` for none.
    lit : (L, H, W) bool
        Light ``l`` reaches the pixel's surface point and falls on its front side.
    visible_pixels, silhouette_pixels : (N,) int64
        Per instance id: pixels where it is seen, and pixels of its silhouette alone, both
        within the image (a part cut by the image border counts only its pixels inside;
        BOP since 2020 counts the silhouette on an enlarged image, so a part cut by the border
        has a smaller visible fraction there).
    """

    depth: np.ndarray
    normals: np.ndarray
    instances: np.ndarray
    lit: np.ndarray
    visible_pixels: np.ndarray
    silhouette_pixels: np.ndarray

    @property
    def visible_fraction(self):
        """``(N,) float64``: visible over silhouette pixels (0 for an instance out of view)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = self.visible_pixels / self.silhouette_pixels
        return np.where(self.silhouette_pixels > 0, frac, 0.0)


class Renderer:
    """Mitsuba scenes of one set of surfaces, cameras and lights: one scene per light.

    Parameters
    ----------
    surfaces : sequence of Surface
    cameras : sequence of sim.rig.Camera
        Square pixels and a centred principal point (as :func:`sim.rig.build_rig` makes).
    lights : sequence of sim.rig.Light
    preset : sim.rig.Quality or str
    """

    def __init__(self, surfaces, cameras, lights, preset):
        self.mi, self.variant = mitsuba()
        self.quality = quality(preset)
        self.cameras, self.lights = tuple(cameras), tuple(lights)
        self.surfaces = tuple(surfaces)
        for cam in self.cameras:
            _check_pinhole(cam)
        ids = [s.id for s in self.surfaces if s.id >= 0]
        if len(set(ids)) != len(ids):
            raise InputError(f"surfaces: instance ids {sorted(ids)}; expected each part instance's id once")
        self._meshes = {}  # key -> mi.Mesh
        self._ids = {}  # key -> instance id
        for k, s in enumerate(self.surfaces):
            key = f"part_{s.id:05d}" if s.id >= 0 else f"bin_{k:03d}"
            self._meshes[key] = self._mesh(key, s)
            self._ids[key] = s.id
        self.instance_count = 1 + max((s.id for s in self.surfaces if s.id >= 0), default=-1)
        self._scenes = {}

    # -- scenes ---------------------------------------------------------------
    def _mesh(self, key, s):
        return _mitsuba_mesh(self.mi, key, s)

    def _sensor(self, cam):
        mi, q = self.mi, self.quality
        fov = np.degrees(2.0 * np.arctan((cam.width / 2.0) / cam.K[0, 0]))
        return {
            "type": "perspective", "fov": float(fov), "fov_axis": "x", "near_clip": 0.01, "far_clip": 100.0,
            "to_world": mi.ScalarTransform4f(mitsuba_to_world(cam).tolist()),
            "sampler": {"type": q.sampler, "sample_count": q.spp},
            "film": {"type": "hdrfilm", "width": cam.width, "height": cam.height, "rfilter": {"type": "box"},
                     "pixel_format": "luminance", "component_format": "float32"},
        }

    def _emitter(self, light):
        if light.kind == "directional":
            return {"type": "directional", "direction": (-light.direction).tolist(),
                    "irradiance": {"type": "uniform", "value": light.irradiance}}
        if light.kind == "point":
            return {"type": "point", "position": light.position.tolist(),
                    "intensity": {"type": "uniform", "value": light.intensity}}
        raise InputError(f"light {light.name}: kind {light.kind!r}; expected directional or point")

    def scene(self, light_index):
        """The Mitsuba scene lit by light ``light_index`` alone (built once)."""
        if light_index not in self._scenes:
            d = {"type": "scene",
                 "integrator": {"type": "path", "max_depth": self.quality.max_depth, "rr_depth": RR_DEPTH},
                 "emitter": self._emitter(self.lights[light_index])}
            for i, cam in enumerate(self.cameras):
                d[f"sensor_{i}"] = self._sensor(cam)
            d.update(self._meshes)
            self._scenes[light_index] = self.mi.load_dict(d, optimize=False)
        return self._scenes[light_index]

    # -- images ---------------------------------------------------------------
    def image(self, camera_index, light_index, seed):
        """``(H, W) float32``: linear radiance, W/(m^2 sr), of camera ``camera_index`` under
        light ``light_index``, with sampler seed ``seed`` (the mean of the quality's passes)."""
        scene = self.scene(light_index)
        q = self.quality
        total = None
        for k in range(q.passes):
            pass_seed = int(seed) if k == 0 else int(np.random.SeedSequence([int(seed), k]).generate_state(1)[0])
            img = np.array(self.mi.render(scene, sensor=camera_index, seed=pass_seed, spp=q.spp), dtype=np.float64)
            total = img if total is None else total + img
        return (total[..., 0] / q.passes).astype(np.float32)

    # -- ground truth ---------------------------------------------------------
    def ground_truth(self, camera_index):
        """:class:`CameraTruth` of one camera."""
        mi = self.mi
        cam = self.cameras[camera_index]
        scene = self.scene(0)
        origin, dirs, z_per_m = cam.pixel_rays()
        hit = _cast(mi, scene, origin, dirs, lights=self.lights)
        H, W = cam.height, cam.width
        ids = np.array([self._ids[s.id()] for s in scene.shapes()], dtype=np.int32)
        inst = np.where(hit["valid"], ids[np.maximum(hit["shape"], 0)], NO_SURFACE).astype(np.int32)
        depth = np.where(hit["valid"], hit["t"] * z_per_m, np.nan).astype(np.float32)
        R_cam_world = cam.T_cam_world[:3, :3]
        n_cam = hit["n"] @ R_cam_world.T
        n_cam = np.where(hit["valid"][:, None], n_cam, 0.0).astype(np.float32)
        visible = np.bincount(inst[inst >= 0], minlength=self.instance_count)
        silhouette = self._silhouettes(cam, origin, dirs)
        return CameraTruth(depth.reshape(H, W), n_cam.reshape(H, W, 3), inst.reshape(H, W),
                           hit["lit"].reshape(len(self.lights), H, W), visible.astype(np.int64), silhouette)

    def _silhouettes(self, cam, origin, dirs):
        """Pixels of each instance's silhouette with nothing else in the scene, from the
        camera's pixel rays (``origin`` (3,), ``dirs`` (H*W, 3))."""
        mi = self.mi
        out = np.zeros(self.instance_count, dtype=np.int64)
        for s, (key, mesh) in zip(self.surfaces, self._meshes.items()):
            iid = s.id
            if iid < 0:
                continue
            uv, z = cam.project(s.vertices)
            if not (z > 0).all():
                raise InputError(f"instance {iid} reaches behind camera {cam.name}; expected the bin in front of it")
            u0, v0 = np.floor(uv.min(axis=0)).astype(int) - 1
            u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + 1
            u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, cam.width - 1), min(v1, cam.height - 1)
            if u1 < u0 or v1 < v0:
                continue
            vv, uu = np.mgrid[v0:v1 + 1, u0:u1 + 1]
            sel = (vv * cam.width + uu).ravel()
            alone = mi.load_dict({"type": "scene", key: mesh}, optimize=False)
            out[iid] = int(_hits(mi, alone, origin, dirs[sel]).sum())
        return out


def _mitsuba_mesh(mi, key, s):
    """A ``mi.Mesh`` of :class:`Surface` ``s``, triangles in ``s.faces`` order."""
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(s.material.to_mitsuba())
    mesh = mi.Mesh(key, vertex_count=len(s.vertices), face_count=len(s.faces), has_vertex_normals=True, props=props)
    params = mi.traverse(mesh)
    for name, values, dtype in (("vertex_positions", s.vertices, np.float32), ("faces", s.faces, np.uint32),
                                ("vertex_normals", s.normals, np.float32)):
        params[name] = type(params[name])(np.asarray(values, dtype=dtype).ravel())  # the variant's buffer type
    params.update()
    return mesh


class RayCaster:
    """Rays against a set of surfaces, with shadow tests towards distant lights (no rendering).

    Parameters
    ----------
    surfaces : sequence of Surface
    """

    def __init__(self, surfaces):
        self.mi, self.variant = mitsuba()
        self.surfaces = tuple(surfaces)
        meshes = {f"s_{k:05d}": _mitsuba_mesh(self.mi, f"s_{k:05d}", s) for k, s in enumerate(self.surfaces)}
        self.scene = self.mi.load_dict({"type": "scene", **meshes}, optimize=False)
        order = {id(m): k for k, m in enumerate(meshes.values())}
        self._surface_of_shape = np.array([order.get(id(sh), -1) for sh in self.scene.shapes()], dtype=np.int64)
        if (self._surface_of_shape < 0).any():  # Mitsuba returned new objects: match by name instead
            names = list(meshes)
            self._surface_of_shape = np.array([names.index(sh.id()) for sh in self.scene.shapes()], dtype=np.int64)

    def cast(self, origins, directions, light_directions=()):
        """Cast rays.

        Parameters
        ----------
        origins : (N, 3) or (3,) float
            Ray origins, the surfaces' frame, metres.
        directions : (N, 3) float
            Unit ray directions.
        light_directions : (L, 3) or (L, N, 3) float, optional
            Unit directions towards distant lights (or one per ray); a hit is lit by one when
            it faces it and nothing is in the way.

        Returns
        -------
        dict
            ``valid`` (N,) bool; ``t`` (N,) float64 distance; ``surface`` (N,) int64 index into
            ``surfaces`` (-1: none); ``prim`` (N,) int64 triangle of that surface; ``n`` (N, 3)
            float64 shading normal facing the ray; ``lit`` (L, N) bool.
        """
        from sim.rig import Light

        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        S = np.asarray(light_directions, dtype=np.float64)
        if S.ndim == 3:
            if S.shape[1:] != d.shape:
                raise InputError(f"light_directions: shape {S.shape}; expected (L, {len(d)}, 3), one per ray")
            lights = [np.ascontiguousarray(S[k]) for k in range(len(S))]
        else:
            lights = [Light(f"l{k}", "directional", np.asarray(s, dtype=np.float64), 1.0)
                      for k, s in enumerate(S.reshape(-1, 3))]
        hit = _cast(self.mi, self.scene, np.asarray(origins, dtype=np.float64), d, lights=lights)
        hit["surface"] = np.where(hit["valid"], self._surface_of_shape[np.maximum(hit["shape"], 0)], -1)
        if "lit" not in hit:
            hit["lit"] = np.zeros((0, len(d)), dtype=bool)
        return hit


def _check_pinhole(cam):
    if not cam.is_centred_pinhole:
        raise InputError(f"camera {cam.name}: K {cam.K.tolist()}; expected square pixels and a centred principal point")


def _cast(mi, scene, origin, dirs, *, lights=()):
    """Cast rays from ``origin`` ((3,), or (N, 3) one per ray) along ``dirs`` ((N, 3), unit, world).

    Returns a dict of arrays: ``valid`` (N,) bool, ``t`` (N,) float64 distance, ``shape``
    (N,) int64 index into ``scene.shapes()`` (-1: none), ``prim`` (N,) int64 triangle index in
    that shape (-1: none), ``n`` (N, 3) float64 world shading normal facing the ray, and with
    ``lights``, ``lit`` (L, N) bool.
    """
    if mi.variant().startswith("scalar"):
        return _cast_scalar(mi, scene, origin, dirs, lights)
    import drjit as dr

    n_rays = len(dirs)
    si = scene.ray_intersect(_rays(mi, origin, dirs))
    dr.eval(si.t, si.n, si.sh_frame.n, si.shape, si.prim_index)  # one kernel for everything read below
    valid = np.array(si.is_valid(), dtype=bool)
    n = np.array(si.sh_frame.n).T.astype(np.float64)  # (3, N) float32 in one conversion, then (N, 3)
    ng = np.array(si.n).T.astype(np.float64)
    facing = np.where(_dot(ng, dirs) > 0, -1.0, 1.0)[:, None]  # turn to face the ray
    n, ng = n * facing, ng * facing
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    registry = np.array(dr.reinterpret_array(mi.UInt32, si.shape), dtype=np.int64)
    index_of = np.full(1 + max(registry.max(initial=0), *_registry_ids(mi, scene)), -1, dtype=np.int64)
    index_of[_registry_ids(mi, scene)] = np.arange(len(scene.shapes()))
    out = {"valid": valid, "t": np.where(valid, np.array(si.t, dtype=np.float64), np.inf),
           "shape": np.where(valid, index_of[registry], -1), "n": n,
           "prim": np.where(valid, np.array(si.prim_index, dtype=np.int64), -1)}
    if lights:
        lit = np.zeros((len(lights), n_rays), dtype=bool)
        for k, light in enumerate(lights):
            if isinstance(light, np.ndarray):  # (N, 3): a distant light's direction per ray
                ray = si.spawn_ray(mi.Vector3f(*[np.ascontiguousarray(light[:, c], dtype=np.float32) for c in range(3)]))
                blocked = np.array(scene.ray_test(ray), dtype=bool)
                front = (_dot(ng, light) > 0) & (_dot(n, light) > 0)
                lit[k] = valid & front & ~blocked
                continue
            if light.kind == "point":
                ray = si.spawn_ray_to(mi.Point3f(*[float(c) for c in light.position]))
                to_light = np.asarray(light.position)[None, :] - (origin + dirs * out["t"][:, None])
            else:
                ray = si.spawn_ray(mi.Vector3f(*[float(c) for c in light.direction]))
                to_light = np.broadcast_to(light.direction, dirs.shape)
            blocked = np.array(scene.ray_test(ray), dtype=bool)
            front = (_dot(ng, to_light) > 0) & (_dot(n, to_light) > 0)
            lit[k] = valid & front & ~blocked
        out["lit"] = lit
    return out


def _dot(a, b):
    """``(N,)``: row-wise dot products of ``(N, 3)`` arrays (faster than einsum on millions of rows)."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _rays(mi, origin, dirs):
    n_rays = len(dirs)
    origin = np.broadcast_to(np.asarray(origin, dtype=np.float32), (n_rays, 3))
    o = mi.Point3f(*[np.ascontiguousarray(origin[:, k]) for k in range(3)])
    d = mi.Vector3f(*[np.ascontiguousarray(dirs[:, k], dtype=np.float32) for k in range(3)])
    return mi.Ray3f(o, d)


def _hits(mi, scene, origin, dirs):
    """``(N,) bool``: whether each ray from ``origin`` ((3,)) along ``dirs`` hits ``scene``."""
    if mi.variant().startswith("scalar"):  # pragma: no cover - the last-resort variant
        o = mi.ScalarPoint3f(*map(float, origin))
        return np.array([bool(scene.ray_test(mi.Ray3f(o, mi.Vector3f(*map(float, d))))) for d in dirs], dtype=bool)
    return np.array(scene.ray_test(_rays(mi, origin, dirs)), dtype=bool)


def _registry_ids(mi, scene):
    """Drjit registry ids of ``scene.shapes()``, in that order (what ``si.shape`` holds)."""
    import drjit as dr

    return [int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s))[0]) for s in scene.shapes()]


def _cast_scalar(mi, scene, origin, dirs, lights):  # pragma: no cover - the last-resort variant
    n_rays = len(dirs)
    index_of = {s.id(): k for k, s in enumerate(scene.shapes())}
    out = {"valid": np.zeros(n_rays, bool), "t": np.full(n_rays, np.inf), "shape": np.full(n_rays, -1, np.int64),
           "prim": np.full(n_rays, -1, np.int64), "n": np.zeros((n_rays, 3)),
           "lit": np.zeros((len(lights), n_rays), bool)}
    origins = np.broadcast_to(np.asarray(origin, dtype=np.float64), (n_rays, 3))
    for i in range(n_rays):
        d = dirs[i]
        si = scene.ray_intersect(mi.Ray3f(mi.ScalarPoint3f(*map(float, origins[i])), mi.Vector3f(*map(float, d))))
        if not si.is_valid():
            continue
        n, ng = np.array(si.sh_frame.n), np.array(si.n)
        if ng @ d > 0:
            n, ng = -n, -ng
        out["valid"][i], out["t"][i], out["shape"][i], out["n"][i] = True, si.t, index_of[si.shape.id()], n / np.linalg.norm(n)
        out["prim"][i] = si.prim_index
        for k, light in enumerate(lights):
            if isinstance(light, np.ndarray):  # a direction per ray
                s = light[i]
                ray = si.spawn_ray(mi.Vector3f(*map(float, s)))
            elif light.kind == "point":
                ray = si.spawn_ray_to(mi.Point3f(*map(float, light.position)))
                s = np.asarray(light.position) - (origins[i] + d * si.t)
            else:
                ray = si.spawn_ray(mi.Vector3f(*map(float, light.direction)))
                s = light.direction
            out["lit"][k, i] = ng @ s > 0 and n @ s > 0 and not scene.ray_test(ray)
    return out
