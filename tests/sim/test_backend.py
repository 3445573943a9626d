"""Mitsuba's variant and LLVM: chosen safely, never aborting the process."""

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


def test_default_choice_is_llvm_ad_mono():
    out = run_python("from sim.backend import mitsuba; print('VARIANT', mitsuba()[1])")
    assert out.returncode == 0, out.stderr
    assert "VARIANT llvm_ad_mono" in out.stdout


@pytest.mark.skipif(not os.path.exists(LLVM15), reason="no system LLVM 15 here")
def test_a_user_llvm_that_aborts_falls_back_to_scalar_with_a_warning(tmp_path):
    out = run_python("import logging; logging.basicConfig()\n"
                     "from sim.backend import mitsuba; print('VARIANT', mitsuba()[1])",
                     DRJIT_LIBLLVM_PATH=LLVM15, BINPICK_CACHE_DIR=str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "VARIANT scalar_rgb" in out.stdout
    assert "does not run Mitsuba's kernels" in out.stderr and "rendering with scalar_rgb" in out.stderr


@pytest.mark.parametrize("env, message", [
    ({backend.VARIANT_ENV: "gpu_fast"}, "$BINPICK_MITSUBA_VARIANT='gpu_fast'; expected one of"),
    ({backend.VARIANT_ENV: "llvm_ad_mono", backend.LLVM_ENV: "/nonexistent/libLLVM.so"},
     "no working LLVM >= 16 was found"),
])
def test_bad_overrides_give_one_line_errors(tmp_path, env, message):
    out = subprocess.run([sys.executable, "-m", "binpick", "scene", "--count", "2", "--quality", "preview",
                          "--out", str(tmp_path / "s")], capture_output=True, text=True, timeout=300,
                         env={**os.environ, **env, "BINPICK_CACHE_DIR": str(tmp_path)})
    assert out.returncode == 1
    assert message in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert not (tmp_path / "s").exists()


def test_scalar_variant_on_request():
    out = run_python("from sim.backend import mitsuba; mi, v = mitsuba(); print('VARIANT', v, mi.variant())",
                     BINPICK_MITSUBA_VARIANT="scalar_rgb")
    assert out.returncode == 0, out.stderr
    assert "VARIANT scalar_rgb scalar_rgb" in out.stdout
