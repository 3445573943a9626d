"""What a run ran on: the machine and the versions of the packages that decide its numbers,
for reports and benchmark results (two runs are comparable only where these agree)."""

import os
import platform
from importlib.metadata import PackageNotFoundError, version

import numpy as np

PACKAGES = ("binpick", "mitsuba", "drjit", "pybullet", "coacd", "trimesh", "opencv-python-headless", "gymnasium",
            "scipy")


def machine(*packages):
    """``{cpu, cores, memory_gib, python, system, numpy, <package>: version...}``."""
    cpu = platform.processor() or "unknown"
    memory = None
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
        with open("/proc/meminfo", encoding="utf-8") as f:
            kib = next((int(line.split()[1]) for line in f if line.startswith("MemTotal")), None)
            memory = round(kib / 2**20, 1) if kib else None
    except OSError:
        pass
    info = {"cpu": cpu, "cores": os.cpu_count(), "memory_gib": memory, "python": platform.python_version(),
            "system": f"{platform.system()} {platform.release()}", "numpy": np.__version__}
    info.update(versions(packages))
    return info


def versions(packages=PACKAGES):
    """``{package: version or None}``."""
    out = {}
    for name in packages:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out
