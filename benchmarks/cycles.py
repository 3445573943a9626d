"""Blender Cycles (CPU) as a comparison renderer for the rendering benchmark.

Cycles runs in a separate virtual environment (Blender's ``bpy`` wheel pins numpy 1.26 and
must never go into the project's Python); :func:`render_cycles` writes the scene to an
``.npz``, runs ``benchmarks/cycles_worker.py`` in that environment and reads the image back.
Install once::

    python3 -m venv .venv-cycles     # in the repository root (git ignores it)
    .venv-cycles/bin/pip install -r benchmarks/requirements-cycles.txt

and point ``$BINPICK_CYCLES_PYTHON`` at another interpreter to use a different one.

The Cycles image of a camera and light is Mitsuba's (``sim.render.Renderer.image``) up to
noise: same radiance units, W/(m^2 sr) (a sun lamp's strength is the irradiance in W/m^2,
and a white Lambertian surface square to it has radiance irradiance/pi in both renderers,
measured on a plane: 0.3183 at 1 W/m^2, 0.1592 at 60 degrees), same pixel grid and
orientation (row 0 at the top), box pixel filter, fixed sample count, no denoiser. Mitsuba's
``max_depth`` counts path vertices including the camera hit; Cycles' ``max_bounces`` counts
bounces after it, so ``max_bounces = max_depth - 2`` (the bench's ``max_depth`` 3: direct
light plus one indirect diffuse bounce). See ``cycles_worker.py`` for every setting.

Measured (2026-12-13, 2 cores, bpy 4.5.15 LTS, Mitsuba 3.9.1 ``llvm_ad_mono``; 30
``holed_block``, recipe seed 1, cam0, light0):

* Agreement, preview 160x120 at 1024 spp each: Cycles over Mitsuba, median ratio 1.0000 on
  lit part pixels (5th-95th percentile 0.989-1.009) and on lit bin pixels; mean ratio 0.995
  on shadowed parts (indirect light only). With ``max_bounces`` one too high the shadowed
  mean is 1.26x Mitsuba's, so the depth mapping is right. Correlation 0.99996; mirrored
  images correlate at -0.14 (left-right) and 0.43 (up-down).
* Noise, default 640x480 (median over lit part pixels of |a - b| / sqrt(2) / mean of two
  seeds): Mitsuba 64 spp 0.00475-0.00481 (three seed pairs). Cycles 64 spp 0.00491 and
  0.00483 (two seed pairs), 68: 0.00534, 72: 0.00508, 76: 0.00502, 80: 0.00466 and 0.00465,
  96: 0.00402, 128: 0.00309. Equal noise lies between 64 and 80 spp; counts between powers
  of two are noisier than 64. Cycles at 80 spp is the first measured count at or below
  Mitsuba's noise.
* Time, 640x480, 2 threads, idle machine: Mitsuba 64 spp 3.9 s; Cycles 64 spp 18.7 s, 80 spp
  24.5 s (CPU 48.6 s), render alone; Cycles' scene build and BVH 0.12-0.18 s.
"""

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from scenes.errors import InputError, MissingDependencyError

PYTHON_ENV = "BINPICK_CYCLES_PYTHON"
DEFAULT_VENV = Path(__file__).resolve().parents[1] / ".venv-cycles"
WORKER = Path(__file__).resolve().with_name("cycles_worker.py")
INSTALL = f"python3 -m venv {DEFAULT_VENV} && {DEFAULT_VENV}/bin/pip install -r benchmarks/requirements-cycles.txt"


def cycles_python():
    """Path of the Python that has ``bpy``: ``$BINPICK_CYCLES_PYTHON``, else
    ``.venv-cycles/bin/python`` in the repository root when it exists, else None."""
    env = os.environ.get(PYTHON_ENV)
    if env:
        return env
    default = DEFAULT_VENV / "bin" / "python"
    return str(default) if default.exists() else None


def max_bounces(max_depth):
    """Cycles' ``max_bounces`` for Mitsuba's ``max_depth`` (path vertices, camera hit included)."""
    if int(max_depth) < 2:
        raise InputError(f"max_depth {max_depth}; expected >= 2 (Mitsuba's direct lighting)")
    return int(max_depth) - 2


def scene_arrays(surfaces, camera, light, *, samples, seed, max_depth, threads=2):
    """The worker's SCENE.npz contents: a dict of numpy arrays."""
    if light.kind != "directional":
        raise InputError(f"light {light.name}: kind {light.kind!r}; the Cycles comparison takes directional only")
    K = np.asarray(camera.K, dtype=np.float64)
    if not camera.is_centred_pinhole:
        raise InputError(f"camera {camera.name}: K {K.tolist()}; expected square pixels and a centred principal point")
    d = {"K": K, "T_world_cam": np.asarray(camera.T_world_cam, dtype=np.float64),
         "width": np.int64(camera.width), "height": np.int64(camera.height),
         "light_direction": np.asarray(light.direction, dtype=np.float64),
         "irradiance": np.float64(light.irradiance), "samples": np.int64(samples), "seed": np.int64(seed),
         "max_bounces": np.int64(max_bounces(max_depth)), "threads": np.int64(threads)}
    for k, s in enumerate(surfaces):
        if s.material.kind != "diffuse":
            raise InputError(f"surface {s.id}: material {s.material.kind!r}; the Cycles comparison takes diffuse only")
        d[f"v{k}"] = np.asarray(s.vertices, dtype=np.float64)
        d[f"f{k}"] = np.asarray(s.faces, dtype=np.int64)
        d[f"n{k}"] = np.asarray(s.normals, dtype=np.float64)
        d[f"albedo{k}"] = np.float64(s.material.albedo)
    return d


def render_cycles(surfaces, camera, light, *, samples, seed, max_depth, threads=2, python=None, timeout=None,
                  info=None):
    """Render ``surfaces`` seen by ``camera`` under ``light`` with Cycles on the CPU.

    Parameters
    ----------
    surfaces : sequence of sim.render.Surface (diffuse materials)
    camera : sim.rig.Camera
    light : sim.rig.Light (directional)
    samples : int
        Samples per pixel (fixed: no adaptive sampling).
    seed : int
        Cycles' seed (taken modulo 2^31).
    max_depth : int
        Mitsuba's path depth; Cycles gets ``max_bounces = max_depth - 2``.
    threads : int
    python : str, optional
        The interpreter with ``bpy``; default :func:`cycles_python`.
    timeout : float, optional
        Seconds before the worker is killed.
    info : dict, optional
        Filled with ``build_seconds``, ``cpu_seconds`` (the render's CPU time, all threads) and
        ``blender_version``.

    Returns
    -------
    image : (H, W) float32
        Linear radiance, W/(m^2 sr), row 0 at the image top.
    seconds : float
        Wall time of the render alone (no Blender start-up, scene build or BVH build).
    """
    python = python or cycles_python()
    if python is None or not (Path(python).exists() or shutil.which(python)):
        raise MissingDependencyError(f"no Python with Blender's bpy (set ${PYTHON_ENV} or install: {INSTALL})")
    arrays = scene_arrays(surfaces, camera, light, samples=samples, seed=seed, max_depth=max_depth, threads=threads)
    with tempfile.TemporaryDirectory(prefix="binpick_cycles_") as tmp:
        scene_path, out_path = Path(tmp) / "scene.npz", Path(tmp) / "out.npz"
        np.savez(scene_path, **arrays)
        proc = subprocess.run([python, "-I", str(WORKER), str(scene_path), str(out_path)], capture_output=True, text=True,
                              timeout=timeout, check=False)
        if proc.returncode != 0 or not out_path.exists():
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            raise RuntimeError(f"Cycles worker exited with {proc.returncode}: {tail[0]}")
        with np.load(out_path) as out:
            image = np.array(out["image"], dtype=np.float32)
            seconds = float(out["seconds"])
            if info is not None:
                info["build_seconds"] = float(out["build_seconds"])
                info["cpu_seconds"] = float(out["cpu_seconds"])
                info["blender_version"] = str(out["blender_version"])
    if image.shape != (camera.height, camera.width):
        raise RuntimeError(f"Cycles image {image.shape}; expected {(camera.height, camera.width)}")
    return image, seconds


if __name__ == "__main__":  # pragma: no cover - a quick check: python benchmarks/cycles.py
    print(cycles_python() or f"no bpy Python; install: {INSTALL}", file=sys.stderr)
