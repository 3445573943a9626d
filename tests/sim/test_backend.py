"""Mitsuba's variant and LLVM: chosen safely, never aborting the process."""

import glob
import os
import subprocess
import sys

import pytest

from sim import backend

LLVM15 = "/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1"


def run_python(code, **env):
    full = {k: v for k, v in os.environ.items() if k not in (backend.LLVM_ENV, backend.VARIANT_ENV)}
    full.update(env)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=full)


def test_the_environment_llvm_is_found_and_works(tmp_path, monkeypatch):
    monkeypatch.setenv("BINPICK_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv(backend.LLVM_ENV, raising=False)
    candidates = backend.llvm_candidates()
    assert candidates and candidates[0].startswith(os.path.join(sys.prefix, "lib"))
    assert all(backend._llvm_version(p) >= backend.MIN_LLVM for p in candidates)
    assert backend._probe(candidates[0]) is True
    assert (tmp_path / "llvm-probe.json").exists()


def test_a_bad_llvm_is_rejected_without_killing_the_process(tmp_path, monkeypatch):
    monkeypatch.setenv("BINPICK_CACHE_DIR", str(tmp_path))
    fake = tmp_path / "libLLVM.so.99"
    fake.write_text("not a library")
    assert backend._probe(str(fake)) is False
    assert backend._probe(str(tmp_path / "absent.so")) is False
    if os.path.exists(LLVM15):  # the system LLVM that aborts Mitsuba's kernels
        assert backend._probe(LLVM15) is False


def test_default_choice_is_llvm_ad_mono_or_cuda():
    out = run_python("from sim.backend import mitsuba; print('VARIANT', mitsuba()[1])")
    assert out.returncode == 0, out.stderr
    expected = "cuda_ad_mono" if glob.glob("/dev/nvidia[0-9]*") else "llvm_ad_mono"
    assert f"VARIANT {expected}" in out.stdout


@pytest.mark.skipif(not os.path.exists(LLVM15), reason="no system LLVM 15 here")
def test_a_user_llvm_that_aborts_falls_back_to_scalar_with_a_warning(tmp_path):
    out = run_python("import logging; logging.basicConfig()\n"
                     "from sim.backend import mitsuba; print('VARIANT', mitsuba()[1])",
                     DRJIT_LIBLLVM_PATH=LLVM15, BINPICK_CACHE_DIR=str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "VARIANT scalar_rgb" in out.stdout
    assert "does not run Mitsuba's kernels" in out.stderr and "rendering with scalar_rgb" in out.stderr


@pytest.mark.parametrize("env, code, message", [
    ({backend.VARIANT_ENV: "gpu_fast"}, 2, "$BINPICK_MITSUBA_VARIANT='gpu_fast'; expected one of"),
    ({backend.VARIANT_ENV: "llvm_ad_mono", backend.LLVM_ENV: "/nonexistent/libLLVM.so"}, 1,
     "no working LLVM >= 16 was found (tried: /nonexistent/libLLVM.so"),
])
def test_bad_overrides_give_one_line_errors(tmp_path, env, code, message):
    out = subprocess.run([sys.executable, "-m", "binpick", "scene", "--count", "2", "--quality", "preview",
                          "--out", str(tmp_path / "s")], capture_output=True, text=True, timeout=300,
                         env={**os.environ, **env, "BINPICK_CACHE_DIR": str(tmp_path)})
    assert out.returncode == code
    assert message in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert not (tmp_path / "s").exists()


def test_scalar_variant_on_request():
    out = run_python("from sim.backend import mitsuba; mi, v = mitsuba(); print('VARIANT', v, mi.variant())",
                     BINPICK_MITSUBA_VARIANT="scalar_rgb")
    assert out.returncode == 0, out.stderr
    assert "VARIANT scalar_rgb scalar_rgb" in out.stdout


SCALAR_SCRIPT = """
import numpy as np, trimesh
from sim.render import Material, Renderer, Surface
from sim.rig import Camera, Light, Quality, intrinsics, look_at
plane = trimesh.Trimesh(np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float) * 0.3,
                        [[0, 1, 2], [0, 2, 3]], process=False)
ball = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
v = np.asarray(ball.vertices)
surfaces = [Surface(0, v + [0.02, 0, 0.03], np.asarray(ball.faces), v / np.linalg.norm(v, axis=1, keepdims=True),
                    Material()),
            Surface(-2, np.asarray(plane.vertices), np.asarray(plane.faces), np.tile([0.0, 0, 1], (4, 1)), Material())]
cam = Camera("c", 32, 24, intrinsics(32, 24, 30.0), look_at((0, 0, 0.6), (0, 0, 0)))
s = np.array([0.5, 0.0, 1.0]) / np.sqrt(1.25)
r = Renderer(surfaces, [cam], [Light("l", "directional", s, 1.0)], Quality("t", 32, 24, 64, 3))
gt = r.ground_truth(0)
np.savez(OUT, image=r.image(0, 0, 1), depth=gt.depth, normals=gt.normals, instances=gt.instances, lit=gt.lit,
         visible=gt.visible_pixels, silhouette=gt.silhouette_pixels)
"""


def test_the_scalar_fallback_renders_the_same_scene(tmp_path):
    import numpy as np

    results = {}
    for variant in ("scalar_rgb", "llvm_ad_mono"):
        out = tmp_path / f"{variant}.npz"
        proc = run_python(f"OUT = {str(out)!r}\n" + SCALAR_SCRIPT, BINPICK_MITSUBA_VARIANT=variant)
        assert proc.returncode == 0, proc.stderr
        results[variant] = np.load(out)
    a, b = results["scalar_rgb"], results["llvm_ad_mono"]
    assert np.array_equal(a["instances"], b["instances"]) and np.array_equal(a["lit"], b["lit"])
    assert np.array_equal(a["visible"], b["visible"]) and np.array_equal(a["silhouette"], b["silhouette"])
    assert np.allclose(a["depth"], b["depth"], atol=1e-6, equal_nan=True)
    assert np.allclose(a["normals"], b["normals"], atol=1e-5)
    lit = b["lit"][0] & (b["instances"] >= 0)
    assert np.median(np.abs(a["image"][lit] / b["image"][lit] - 1)) < 0.02  # same radiance up to noise
