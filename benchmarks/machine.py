"""The machine a benchmark ran on, for its results file."""

import os
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np


def machine(*packages):
    """``{cpu, cores, python, system, numpy, <package>: version...}``."""
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "system": f"{platform.system()} {platform.release()}", "numpy": np.__version__}
    for name in packages:
        try:
            info[name] = version(name)
        except PackageNotFoundError:
            info[name] = None
    return info


def write_results(out, name, results, report):
    """Write ``results`` as ``<out>/<name>.json`` and ``report(results)`` (Markdown) as
    ``<out>/<name>.md``, each atomically, and print the report."""
    import json

    from scenes.files import atomic_write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    text = report(results)
    atomic_write_text(out / f"{name}.json", json.dumps(results, indent=2) + "\n")
    atomic_write_text(out / f"{name}.md", text)
    print(text)
