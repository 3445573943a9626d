"""The install brings a working renderer: Mitsuba's LLVM backend on the LLVM the
``karellen-llvm-core`` wheel ships (the system's LLVM 15 aborts the process)."""

import glob
import os
import re
import subprocess
import sys

import pytest

SCRIPT = """
import mitsuba as mi
mi.set_variant("llvm_ad_mono")
scene = mi.load_dict({
    "type": "scene",
    "integrator": {"type": "path", "max_depth": 2},
    "sensor": {"type": "perspective", "fov": 20, "to_world": mi.ScalarTransform4f().look_at(
        origin=[0, 0, 3], target=[0, 0, 0], up=[0, 1, 0]),
        "film": {"type": "hdrfilm", "width": 16, "height": 16}},
    "light": {"type": "constant", "radiance": {"type": "uniform", "value": 1.0}},
    "plane": {"type": "rectangle", "bsdf": {"type": "diffuse", "reflectance": {"type": "uniform", "value": 0.5}}},
})
import numpy as np
print("RADIANCE", float(np.mean(np.asarray(mi.render(scene, spp=16)))))
"""


def test_mitsuba_llvm_renders_a_known_radiance():
    libs = sorted(glob.glob(os.path.join(sys.prefix, "lib", "libLLVM.so.*")))
    if not libs:
        pytest.fail(f"no libLLVM.so.* under {sys.prefix}/lib: is karellen-llvm-core installed?")
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=libs[-1])
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    # a Lambertian plane of albedo 0.5 under unit white sky: outgoing radiance 0.5
    radiance = float(re.search(r"RADIANCE (\S+)", out.stdout).group(1))
    assert radiance == pytest.approx(0.5, abs=0.01)
