"""A rendered scene: the pipeline recipe -> pile -> images + ground truth, its folder, and
the loader that reads the folder back.

The scene folder (every file flat in one folder; C = 2 cameras, L = 3 lights)::

    recipe.json             the recipe (scenes.recipe.SceneRecipe)
    cameras.json            per camera: name, width, height, K (3x3), T_world_cam (4x4, OpenCV)
    lights.json             per light: name, kind, direction (world, towards the light),
                            irradiance W/m^2 (+ position, intensity of a point light), and
                            the directions in each camera's frame
    poses.json              the drop's ground truth (T_world_bin, checks) and per instance:
                            id, part, T_world_obj, per camera T_cam_obj, visible_fraction,
                            visible_pixels, silhouette_pixels; part summaries
    cam{c}_light{l}.npy     (H, W) float32 linear radiance, W/(m^2 sr)
    cam{c}_depth.npy        (H, W) float32 z-depth in metres, NaN where no surface
    cam{c}_normals.npy      (H, W, 3) float32 unit normals, camera frame, 0 where no surface
    cam{c}_instances.npy    (H, W) int32 instance id, -2 bin and ground, -1 nothing
    cam{c}_lit.npy          (L, H, W) bool, light l reaches the surface seen in the pixel
    cam{c}_light{l}.png     display previews (sRGB, one exposure for all six)
    contact_sheet.png       the six images, depth, normals and instances of both cameras
    scene.json              written last: format version, quality preset, renderer and
                            seeds, and the SHA-256 of every other file

A folder without ``scene.json``, or whose files do not match its checksums, is an
incomplete (interrupted, or half-rewritten) scene and :func:`load_scene` refuses it.
Nothing in the folder records wall time, so one recipe, seed and preset give a folder
that is equal byte for byte on every run.
"""

import hashlib
import io
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenes.errors import InputError
from scenes.files import atomic_write_bytes, staged_output_dir
from scenes.library import load_part
from scenes.recipe import SceneRecipe
from sim.rig import Camera, Light, QUALITIES, Quality, build_rig, quality

log = logging.getLogger(__name__)

FORMAT = "binpick-scene"
FORMAT_VERSION = 1
CAMERAS, LIGHTS = 2, 3


def image_name(c, l):
    return f"cam{c}_light{l}"


TRUTH_FILES = ("depth", "normals", "instances", "lit")
DATA_FILES = tuple(
    [f"{image_name(c, l)}.npy" for c in range(CAMERAS) for l in range(LIGHTS)]
    + [f"cam{c}_{k}.npy" for c in range(CAMERAS) for k in TRUTH_FILES]
)
PICTURE_FILES = tuple([f"{image_name(c, l)}.png" for c in range(CAMERAS) for l in range(LIGHTS)] + ["contact_sheet.png"])
JSON_FILES = ("recipe.json", "cameras.json", "lights.json", "poses.json")
SCENE_FILES = JSON_FILES + DATA_FILES + PICTURE_FILES + ("scene.json",)  # scene.json last: it marks completion


@dataclass(frozen=True, eq=False)
class SceneInstance:
    """Ground truth of one part instance.

    Attributes
    ----------
    id : int
    part : str
        The recipe's part name (built-in name or mesh path).
    T_world_obj : (4, 4) float64
    T_cam_obj : (C, 4, 4) float64
        Per camera.
    visible_fraction : (C,) float64
        Visible pixels over the pixels of its unoccluded silhouette, per camera.
    """

    id: int
    part: str
    T_world_obj: np.ndarray
    T_cam_obj: np.ndarray
    visible_fraction: np.ndarray


@dataclass(frozen=True, eq=False)
class Scene:
    """A rendered scene, in memory or read back by :func:`load_scene`.

    Attributes
    ----------
    recipe : scenes.recipe.SceneRecipe
    quality : sim.rig.Quality
    cameras : tuple of sim.rig.Camera
    lights : tuple of sim.rig.Light
    images : (C, L, H, W) float32
        Linear radiance of camera c under light l alone.
    truths : tuple of sim.render.CameraTruth
    instances : tuple of SceneInstance
    drop : dict
        The drop's JSON ground truth (``T_world_bin``, ``checks``, ``instances``).
    renderer : dict
        Mitsuba version, variant, integrator and the seed of every image.
    """

    recipe: SceneRecipe
    quality: Quality
    cameras: tuple
    lights: tuple
    images: np.ndarray
    truths: tuple
    instances: tuple
    drop: dict
    renderer: dict

    @property
    def ok(self):
        """The pile passed the drop's checks."""
        return bool(self.drop["checks"]["ok"])

    def parts(self):
        """``{name: scenes.part.Part}`` of the recipe's parts (loaded on demand)."""
        return {pc.part: load_part(pc.part, units=pc.units, density=pc.density) for pc in self.recipe.parts}


def render_scene(recipe, preset="default", *, parts=None, progress=None):
    """Drop the recipe's pile and render it: the whole sensor, both cameras, all lights.

    Parameters
    ----------
    recipe : scenes.recipe.SceneRecipe
    preset : str or sim.rig.Quality
    parts : dict of str -> scenes.part.Part, optional
    progress : callable(str), optional
        Called before each rendering step with a short description.

    Returns
    -------
    Scene
    """
    from sim.drop import drop

    if parts is None:
        parts = {pc.part: load_part(pc.part, units=pc.units, density=pc.density) for pc in recipe.parts}
    (progress or (lambda text: None))("dropping the parts")
    result = drop(recipe, parts=parts)
    return render_instances(recipe, result.instances, preset, parts=parts, drop_truth=result.ground_truth(),
                            progress=progress)


def render_instances(recipe, instances, preset="default", *, parts=None, drop_truth=None, progress=None):
    """Render parts at given poses (no drop): :func:`render_scene`'s second half, for a pile
    the caller placed (a test's known pose, a pile after a pick).

    Parameters
    ----------
    recipe : scenes.recipe.SceneRecipe
        The bin, the rig, the parts' materials and the seed of the images.
    instances : sequence of sim.drop.Instance
    preset, parts, progress
        As :func:`render_scene`.
    drop_truth : dict, optional
        The drop's ground truth (``T_world_bin``, ``checks``, ``instances``); by default the
        bin at the origin and checks that say the poses were placed, not dropped.
    """
    from sim.backend import mitsuba
    from sim.render import Renderer, render_seed, scene_surfaces

    mi, variant = mitsuba()
    preset = quality(preset)
    if parts is None:
        parts = {pc.part: load_part(pc.part, units=pc.units, density=pc.density) for pc in recipe.parts}
    ids = [int(i.id) for i in instances]
    if ids != list(range(len(ids))):
        raise InputError(f"instances: ids {ids[:8]}{'...' if len(ids) > 8 else ''}; expected 0, 1, ... in order "
                         "(renumber the instances left after a pick)")
    unknown = sorted({i.part for i in instances} - set(parts))
    if unknown:
        raise InputError(f"instances: part {unknown[0]!r} is not among the recipe's parts "
                         f"({', '.join(sorted(parts))})")
    say = progress or (lambda text: None)
    placed = tuple(instances)
    cameras, lights = build_rig(recipe.rig, preset)
    renderer = Renderer(scene_surfaces(recipe, placed, parts), cameras, lights, preset)
    seeds = [[render_seed(recipe.seed, c, l) for l in range(len(lights))] for c in range(len(cameras))]
    images = np.empty((len(cameras), len(lights), preset.height, preset.width), dtype=np.float32)
    for c in range(len(cameras)):
        for l in range(len(lights)):
            say(f"rendering {cameras[c].name} under {lights[l].name}")
            images[c, l] = renderer.image(c, l, seeds[c][l])
    say("casting ground-truth rays")
    truths = tuple(renderer.ground_truth(c) for c in range(len(cameras)))
    instances = tuple(
        SceneInstance(i.id, i.part, np.asarray(i.T_world_obj, dtype=np.float64),
                      np.stack([cam.T_cam_world @ i.T_world_obj for cam in cameras]),
                      np.array([t.visible_fraction[i.id] for t in truths]))
        for i in placed
    )
    import drjit

    llvm = os.environ.get("DRJIT_LIBLLVM_PATH") if variant.startswith("llvm") else None
    info = {"mitsuba": mi.__version__, "drjit": drjit.__version__, "variant": variant,
            "llvm": os.path.basename(llvm) if llvm else None, "integrator": "path",
            "max_depth": preset.max_depth, "rr_depth": _rr_depth(), "sampler": preset.sampler, "spp": preset.spp,
            "passes": preset.passes,
            "pixel_filter": "box", "seeds": seeds}
    if drop_truth is None:
        drop_truth = {"T_world_bin": np.eye(4).tolist(), "instances": [i.to_dict() for i in placed],
                      "checks": {"ok": True, "placed": True, "failures": []}}
    drop_truth = dict(drop_truth)
    drop_truth["parts"] = {name: part.summary() for name, part in parts.items()}
    return Scene(recipe, preset, cameras, lights, images, truths, instances, drop_truth, info)


def _rr_depth():
    from sim.render import RR_DEPTH
    return RR_DEPTH


# -- writing -----------------------------------------------------------------------
def write_scene(scene, out):
    """Write ``scene`` as a scene folder at ``out``, atomically (see the module docstring).

    Returns the folder's Path.
    """
    with staged_output_dir(out, owned=SCENE_FILES) as stage:
        write_scene_files(scene, stage)
    return Path(out)


def write_scene_files(scene, stage):
    """Write the files of ``scene`` into the folder ``stage`` (a staging folder of
    :func:`scenes.files.staged_output_dir` with ``owned=SCENE_FILES``), ``scene.json`` last."""
    stage = Path(stage)
    for name, data in scene_files(scene).items():
        atomic_write_bytes(stage / name, data)


def scene_files(scene):
    """The bytes of every file of ``scene``'s folder, without writing them.

    Returns
    -------
    dict of str -> bytes
        ``{file name: content}`` in the order of writing, ``scene.json`` (which holds the
        SHA-256 of every other file) last.
    """
    from sim.contact_sheet import contact_sheet, exposure, tone_map
    from sim.preview import encode_png

    blobs = {}

    def put(name, data):
        blobs[name] = data

    put("recipe.json", scene.recipe.to_json().encode())
    put("cameras.json", _json({"cameras": [c.to_dict() for c in scene.cameras]}))
    put("lights.json", _json({
        "lights": [l.to_dict() for l in scene.lights],
        "directions_in_camera": {c.name: [(c.T_cam_world[:3, :3] @ l.direction).tolist() for l in scene.lights]
                                 for c in scene.cameras},
    }))
    put("poses.json", _json({
        **{k: v for k, v in scene.drop.items() if k != "instances"},
        "instances": [{
            "id": i.id, "part": i.part, "T_world_obj": i.T_world_obj.tolist(),
            "T_cam_obj": {c.name: i.T_cam_obj[k].tolist() for k, c in enumerate(scene.cameras)},
            "visible_fraction": {c.name: float(i.visible_fraction[k]) for k, c in enumerate(scene.cameras)},
            "visible_pixels": {c.name: int(t.visible_pixels[i.id]) for c, t in zip(scene.cameras, scene.truths)},
            "silhouette_pixels": {c.name: int(t.silhouette_pixels[i.id])
                                  for c, t in zip(scene.cameras, scene.truths)},
        } for i in scene.instances],
    }))
    for c in range(len(scene.cameras)):
        for l in range(len(scene.lights)):
            put(f"{image_name(c, l)}.npy", _npy(scene.images[c, l]))
        t = scene.truths[c]
        put(f"cam{c}_depth.npy", _npy(t.depth))
        put(f"cam{c}_normals.npy", _npy(t.normals))
        put(f"cam{c}_instances.npy", _npy(t.instances))
        put(f"cam{c}_lit.npy", _npy(t.lit))
    scale = exposure(scene.images)
    for c in range(len(scene.cameras)):
        for l in range(len(scene.lights)):
            put(f"{image_name(c, l)}.png", encode_png(tone_map(scene.images[c, l], scale)))
    put("contact_sheet.png", encode_png(contact_sheet(
        scene.images, scene.truths, camera_names=[c.name for c in scene.cameras],
        light_names=[l.name for l in scene.lights])))
    files = {name: hashlib.sha256(data).hexdigest() for name, data in blobs.items()}
    blobs["scene.json"] = (json.dumps({
        "format": FORMAT, "format_version": FORMAT_VERSION, "quality": scene.quality.to_dict(),
        "renderer": scene.renderer, "instance_count": len(scene.instances), "drop_ok": scene.ok,
        "files": files,
    }, indent=2) + "\n").encode("utf-8")
    return blobs


def _json(obj):
    return (json.dumps(obj, indent=2, allow_nan=False) + "\n").encode()


def _npy(array):
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(array), allow_pickle=False)
    return buf.getvalue()


# -- reading -----------------------------------------------------------------------
def load_scene(path):
    """Read a scene folder written by :func:`write_scene` (or ``binpick scene``).

    Raises
    ------
    InputError
        The folder is missing, incomplete, modified since it was written, or not a scene.
    """
    root = Path(path)
    where = f"scene {path}"
    if not root.is_dir():
        raise InputError(f"{where}: not a folder; expected a scene folder written by binpick scene")
    manifest = _read_json(root, "scene.json", where, missing="no scene.json, so the scene is incomplete "
                          "(interrupted while written) or not a scene folder; expected the output of binpick scene")
    if not isinstance(manifest, dict):
        raise InputError(f"{where}/scene.json: a JSON {type(manifest).__name__}; expected the object binpick scene writes")
    if manifest.get("format") != FORMAT or manifest.get("format_version") != FORMAT_VERSION:
        raise InputError(f"{where}/scene.json: format {manifest.get('format')!r} version "
                         f"{manifest.get('format_version')!r}; expected {FORMAT!r} version {FORMAT_VERSION}")
    files = manifest.get("files")
    if not isinstance(files, dict) or set(files) != set(SCENE_FILES) - {"scene.json"}:
        raise InputError(f"{where}/scene.json: its file list is not that of a scene; expected {len(SCENE_FILES) - 1} files")
    blobs = {}
    for name, digest in files.items():
        try:
            data = (root / name).read_bytes()
        except FileNotFoundError:
            raise InputError(f"{where}: {name} is missing; the scene is incomplete") from None
        except OSError as exc:
            raise InputError(f"{where}: {name} cannot be read ({exc.strerror})") from None
        if hashlib.sha256(data).hexdigest() != digest:
            raise InputError(f"{where}: {name} does not match the checksum in scene.json; the folder was modified "
                             "or half-rewritten (render it again)")
        blobs[name] = data
    try:
        return _parse(blobs, manifest, where)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, EOFError, RecursionError) as exc:
        raise InputError(f"{where}: malformed scene files ({type(exc).__name__}: {exc}); "
                         "expected the output of binpick scene") from None


def _parse(blobs, manifest, where):
    from sim.render import CameraTruth

    recipe = SceneRecipe.from_json(blobs["recipe.json"].decode("utf-8"), name=f"{where}/recipe.json")
    q = manifest.get("quality", {})
    try:
        preset = Quality(**q)
    except (TypeError, InputError):
        raise InputError(f"{where}/scene.json: quality {q!r}; expected one like {QUALITIES['default'].to_dict()}") from None
    cams_doc, lights_doc, poses = (json.loads(blobs[n]) for n in ("cameras.json", "lights.json", "poses.json"))
    cameras = tuple(Camera.from_dict(d, name=f"{where}/cameras.json[{k}]") for k, d in enumerate(cams_doc["cameras"]))
    lights = tuple(Light.from_dict(d, name=f"{where}/lights.json[{k}]") for k, d in enumerate(lights_doc["lights"]))
    if len(cameras) != CAMERAS or len(lights) != LIGHTS:
        raise InputError(f"{where}: {len(cameras)} cameras and {len(lights)} lights; expected {CAMERAS} and {LIGHTS}")
    H, W = cameras[0].height, cameras[0].width
    images = np.stack([[_array(blobs, f"{image_name(c, l)}.npy", where, (H, W), np.float32)
                        for l in range(LIGHTS)] for c in range(CAMERAS)])
    n = len(poses["instances"])
    truths = []
    for c in range(CAMERAS):
        inst = _array(blobs, f"cam{c}_instances.npy", where, (H, W), np.int32)
        visible = np.bincount(inst[inst >= 0], minlength=n)
        silhouette = np.array([i["silhouette_pixels"][cameras[c].name] for i in poses["instances"]], dtype=np.int64)
        truths.append(CameraTruth(
            _array(blobs, f"cam{c}_depth.npy", where, (H, W), np.float32),
            _array(blobs, f"cam{c}_normals.npy", where, (H, W, 3), np.float32), inst,
            _array(blobs, f"cam{c}_lit.npy", where, (LIGHTS, H, W), np.bool_), visible[:n], silhouette))
    instances = tuple(
        SceneInstance(int(i["id"]), str(i["part"]), np.asarray(i["T_world_obj"], dtype=np.float64),
                      np.stack([np.asarray(i["T_cam_obj"][c.name], dtype=np.float64) for c in cameras]),
                      np.array([float(i["visible_fraction"][c.name]) for c in cameras]))
        for i in poses["instances"]
    )
    drop = {k: v for k, v in poses.items()}
    return Scene(recipe, preset, cameras, lights, images, tuple(truths), instances, drop, manifest.get("renderer", {}))


def _read_json(root, name, where, *, missing):
    try:
        return json.loads((root / name).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{where}: {missing}") from None
    except (OSError, ValueError, RecursionError) as exc:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise InputError(f"{where}/{name}: unreadable ({exc}); expected JSON written by binpick scene") from None


def _array(blobs, name, where, shape, dtype):
    try:
        a = np.load(io.BytesIO(blobs[name]), allow_pickle=False)
    except (ValueError, EOFError, OSError) as exc:
        raise InputError(f"{where}/{name}: not a .npy array ({exc or type(exc).__name__})") from None
    if a.shape != shape or a.dtype != dtype:
        raise InputError(f"{where}/{name}: {a.dtype} array of shape {a.shape}; expected {np.dtype(dtype)} {shape}")
    return a
