"""Render one scene with Blender Cycles (CPU): the worker of ``benchmarks/cycles.py``.

Runs inside a separate virtual environment that has Blender's ``bpy`` module; it imports only
``bpy``, ``numpy`` and the standard library, never the project. Usage::

    python cycles_worker.py SCENE.npz OUT.npz

Install (never into the project's own Python: ``bpy`` pins numpy 1.26 and the project runs
numpy 2)::

    python3 -m venv .venv-cycles     # in the repository root (git ignores it)
    .venv-cycles/bin/pip install -r benchmarks/requirements-cycles.txt

(``bpy`` wheels are built for one Python each; 4.2-5.0 take 3.11. 4.5.15 LTS is the version
checked here; 5.0 renamed and removed parts of the Python API and is untried.)

SCENE.npz holds, for each surface ``k = 0, 1, ...``: ``v{k}`` (V, 3) float64 world vertices in
metres, ``f{k}`` (F, 3) int faces, ``n{k}`` (V, 3) unit shading normals, ``albedo{k}`` float;
and ``K`` (3, 3) OpenCV intrinsics (square pixels, centred principal point), ``T_world_cam``
(4, 4) OpenCV camera-to-world (x right, y down, z forward), ``width``, ``height``,
``light_direction`` (3,) unit vector from the scene towards a directional light,
``irradiance`` W/m^2, ``samples``, ``seed``, ``max_bounces`` (Cycles' own count, see below),
``threads``.

OUT.npz holds ``image`` (H, W) float32 linear radiance, W/(m^2 sr), row 0 at the image top,
the mean of R, G and B (the scene is grey under a white light, so the three are equal and
the mean is also the luminance); ``seconds``, the wall time of the timed render alone;
``cpu_seconds``, the CPU time of that render summed over threads (divided by ``threads`` it
estimates the wall time on an otherwise idle machine);
``build_seconds``, building the scene plus a warm-up render of a tiny border region (Cycles'
scene sync, BVH build and kernel loading, kept through ``use_persistent_data`` so the timed
render does not redo them);
``blender_version``.

How the scene matches Mitsuba's (``sim.render``):

* Camera: Blender's camera looks along its -z with +y up, so ``T_world_blendercam =
  T_world_cam @ diag(1, -1, -1, 1)``; focal length from ``K[0, 0]`` with a horizontal sensor
  fit. Blender's image centre is at (W/2, H/2) in corner coordinates, i.e. ((W-1)/2, (H-1)/2)
  in OpenCV's pixel-centre coordinates: the centred principal point.
* Light: a sun lamp of angle 0 (a delta light like Mitsuba's ``directional``). Cycles' sun
  ``energy`` is the irradiance in W/m^2 with the same convention as Mitsuba (a white
  Lambertian surface square to the light has radiance ``irradiance / pi``), checked by
  rendering such a plane: see ``benchmarks/cycles.py``.
* Path length: Mitsuba's ``max_depth`` counts path vertices including the camera hit
  (1: emitters seen directly, 2: direct lighting, 3: one indirect bounce); Cycles'
  ``max_bounces`` counts the bounces after the camera hit (0: direct lighting only), so
  ``max_bounces = max_depth - 2``; diffuse, glossy and total bounces all get it.
* Materials: a Diffuse BSDF of roughness 0 (Lambertian) and colour ``albedo``; world black;
  the shading normals as custom split normals on smooth faces.
* Film: box pixel filter of width 1 px (a pixel integrates its own square, like Mitsuba's
  ``box``), no denoising, no adaptive sampling, no sample clamping, no glossy filter, no
  light threshold, Standard view transform with no look and exposure 0; the image is saved
  as a 32-bit float EXR (scene-linear) and read back. The sampling pattern stays Cycles'
  default (``AUTOMATIC``); its noise is lowest at powers of two (see ``cycles.py``).
* Ray offsets: Cycles' shadow-terminator geometry offset (default 0.1) is set to 0, which
  Mitsuba does not have either.
"""

import os
import resource
import sys
import tempfile
import time

# This folder holds the project's ``cycles.py``, which would shadow Blender's own ``cycles``
# add-on (the render engine) when bpy registers it: take the folder off the path first.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

import bpy
import numpy as np

BLENDER_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])  # T_cvcam_blendercam


def main(argv):
    if len(argv) != 3:
        sys.exit(f"usage: {argv[0]} SCENE.npz OUT.npz")
    data = np.load(argv[1])
    t0 = time.perf_counter()
    scene = build_scene(data)
    out_dir = tempfile.mkdtemp(prefix="cycles_")
    exr = os.path.join(out_dir, "render.exr")
    # Warm-up: a render of a tiny border region does Cycles' scene sync, BVH build and kernel
    # loading, which use_persistent_data keeps for the timed render. (Persistent data ignores
    # a changed sample count in 4.5, so the warm-up renders at the full count, not 1 sample.)
    r = scene.render
    r.use_border, r.use_crop_to_border = True, False
    r.border_min_x, r.border_min_y = 0.0, 0.0  # at least 8x8 px: Blender refuses a border under a pixel
    r.border_max_x = min(1.0, max(0.02, 8.0 / r.resolution_x))
    r.border_max_y = min(1.0, max(0.02, 8.0 / r.resolution_y))
    bpy.ops.render.render()
    r.use_border = False
    build = time.perf_counter() - t0
    t1, c1 = time.perf_counter(), _cpu()
    bpy.ops.render.render()
    seconds, cpu = time.perf_counter() - t1, _cpu() - c1
    image = read_render(exr, int(data["width"]), int(data["height"]))
    np.savez(argv[2], image=image, seconds=np.float64(seconds), cpu_seconds=np.float64(cpu),
             build_seconds=np.float64(build), blender_version=np.array(bpy.app.version_string))


def _cpu():
    """CPU seconds of this process so far, all threads (user and system)."""
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def build_scene(data):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    _settings(scene, data)
    _world(scene)
    k = 0
    materials = {}
    while f"v{k}" in data:
        albedo = float(data[f"albedo{k}"])
        if albedo not in materials:
            materials[albedo] = _material(albedo)
        _mesh_object(scene, f"surface_{k:05d}", data[f"v{k}"], data[f"f{k}"], data[f"n{k}"], materials[albedo])
        k += 1
    _camera(scene, np.asarray(data["K"], dtype=np.float64), np.asarray(data["T_world_cam"], dtype=np.float64),
            int(data["width"]))
    _sun(scene, np.asarray(data["light_direction"], dtype=np.float64), float(data["irradiance"]))
    return scene


def _settings(scene, data):
    r, c = scene.render, scene.cycles
    r.engine = "CYCLES"
    c.device = "CPU"
    r.resolution_x, r.resolution_y = int(data["width"]), int(data["height"])
    r.resolution_percentage = 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.threads_mode = "FIXED"
    r.threads = max(1, int(data["threads"]))
    r.use_persistent_data = True
    r.use_compositing = False
    r.use_sequencer = False
    r.film_transparent = False
    r.use_motion_blur = False
    c.samples = int(data["samples"])
    c.seed = int(data["seed"]) % (2 ** 31)
    c.use_animated_seed = False
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.use_preview_denoising = False
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = 0.0
    c.blur_glossy = 0.0
    c.caustics_reflective = True
    c.caustics_refractive = True
    c.light_sampling_threshold = 0.0
    c.pixel_filter_type = "BOX"
    c.filter_width = 1.0
    c.film_exposure = 1.0
    bounces = max(0, int(data["max_bounces"]))
    c.max_bounces = c.diffuse_bounces = c.glossy_bounces = bounces
    c.transmission_bounces = c.volume_bounces = c.transparent_max_bounces = bounces
    vs = scene.view_settings
    scene.display_settings.display_device = "sRGB"
    vs.view_transform = "Standard"
    vs.look = "None"
    vs.exposure = 0.0
    vs.gamma = 1.0
    vs.use_curve_mapping = False
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_depth = "32"
    r.image_settings.exr_codec = "ZIP"
    r.image_settings.color_mode = "RGB"


def _world(scene):
    world = bpy.data.worlds.new("black")
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    bg.inputs["Strength"].default_value = 0.0
    scene.world = world


def _material(albedo):
    mat = bpy.data.materials.new(f"diffuse_{albedo:g}")
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    bsdf = nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (albedo, albedo, albedo, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.0
    out = nodes.new("ShaderNodeOutputMaterial")
    mat.node_tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat


def _mesh_object(scene, name, vertices, faces, normals, material):
    v = np.ascontiguousarray(vertices, dtype=np.float32)
    f = np.ascontiguousarray(faces, dtype=np.int32)
    n = np.asarray(normals, dtype=np.float64)
    n = (n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)).astype(np.float32)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(v))
    mesh.vertices.foreach_set("co", v.ravel())
    mesh.loops.add(f.size)
    mesh.loops.foreach_set("vertex_index", f.ravel())
    mesh.polygons.add(len(f))
    mesh.polygons.foreach_set("loop_start", np.arange(0, f.size, 3, dtype=np.int32))
    mesh.update()
    mesh.polygons.foreach_set("use_smooth", np.ones(len(f), dtype=bool))
    mesh.normals_split_custom_set_from_vertices(n)
    mesh.materials.append(material)
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    if hasattr(obj, "cycles") and hasattr(obj.cycles, "shadow_terminator_geometry_offset"):
        obj.cycles.shadow_terminator_geometry_offset = 0.0
        obj.cycles.shadow_terminator_offset = 0.0
    scene.collection.objects.link(obj)
    return obj


def _camera(scene, K, T_world_cam, width):
    cam = bpy.data.cameras.new("camera")
    cam.type = "PERSP"
    cam.sensor_fit = "HORIZONTAL"
    cam.sensor_width = 36.0
    cam.lens = float(K[0, 0]) * cam.sensor_width / width
    cam.shift_x = cam.shift_y = 0.0
    cam.clip_start, cam.clip_end = 0.01, 100.0
    obj = bpy.data.objects.new("camera", cam)
    obj.matrix_world = _matrix(T_world_cam @ BLENDER_TO_CV)
    scene.collection.objects.link(obj)
    scene.camera = obj


def _sun(scene, direction, irradiance):
    sun = bpy.data.lights.new("sun", "SUN")
    sun.energy = irradiance  # W/m^2: Cycles' convention is Mitsuba's (checked, see the module docstring)
    sun.angle = 0.0
    sun.color = (1.0, 1.0, 1.0)
    if hasattr(sun, "cycles"):
        sun.cycles.cast_shadow = True
    sun.use_shadow = True
    obj = bpy.data.objects.new("sun", sun)
    # a sun shines along its local -z: local +z goes to `direction` (towards the light)
    z = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, z
    obj.matrix_world = _matrix(T)
    scene.collection.objects.link(obj)


def _matrix(T):
    """A ``mathutils.Matrix`` of a (4, 4) numpy transform (both act on column vectors)."""
    import mathutils

    return mathutils.Matrix(np.asarray(T, dtype=np.float64).tolist())


def read_render(path, width, height):
    """Save the Render Result as a float EXR, read it back: (H, W) float32, row 0 at the top."""
    result = bpy.data.images["Render Result"]
    result.save_render(filepath=path)
    img = bpy.data.images.load(path)
    img.colorspace_settings.name = "Non-Color"  # the stored scene-linear values, untouched
    px = np.empty(width * height * img.channels, dtype=np.float32)
    img.pixels.foreach_get(px)
    rgba = px.reshape(height, width, img.channels)[::-1]  # Blender's rows go bottom to top
    return rgba[..., :3].mean(axis=2).astype(np.float32)


if __name__ == "__main__":
    main(sys.argv)
