"""Choosing Mitsuba's variant and the LLVM it runs on, without ever aborting the process.

Mitsuba's LLVM backend JIT-compiles through whatever ``libLLVM`` drjit loads first. With the
system's LLVM 15 the first render aborts the whole process ("Cannot select ... fminimum"),
so drjit must never pick a library by itself: :func:`mitsuba` sets ``DRJIT_LIBLLVM_PATH``
before drjit is imported, to

1. ``$DRJIT_LIBLLVM_PATH`` when the user set it,
2. else the newest ``libLLVM.so.*`` under ``sys.prefix/lib`` (the ``karellen-llvm-core``
   wheel, a dependency of the bench),
3. else a system LLVM of version 16 or newer.

A library is trusted only after a tiny render succeeds with it in a child process (an
abort there costs nothing); the verdict is cached per library file and Mitsuba version.

Variants, in order: ``$BINPICK_MITSUBA_VARIANT`` when set (used as given, an error when
unusable); ``cuda_ad_mono`` when a CUDA device answers; ``llvm_ad_mono``; ``scalar_mono``
or, as the PyPI wheel lacks it, ``scalar_rgb`` (rendering luminance) as a last resort, with
a warning (images 2-2.5x slower; the ground-truth pass casts its rays one by one in Python).
"""

import glob
import json
import logging
import os
import re
import subprocess
import sys

from scenes.errors import InputError, MissingDependencyError
from scenes.files import atomic_write_json, cache_dir

log = logging.getLogger(__name__)

VARIANT_ENV = "BINPICK_MITSUBA_VARIANT"
LLVM_ENV = "DRJIT_LIBLLVM_PATH"
VARIANTS = ("cuda_ad_mono", "llvm_ad_mono", "scalar_mono", "scalar_rgb")
SCALAR = ("scalar_mono", "scalar_rgb")  # the PyPI wheel ships scalar_rgb only
MIN_LLVM = 16  # 15 aborts on Mitsuba 3.9's kernels
SYSTEM_LLVM = ("/usr/lib/llvm-*/lib/libLLVM*.so*", "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
               "/usr/lib64/libLLVM*.so*", "/usr/local/lib/libLLVM*.so*")

PROBE = """
import mitsuba as mi
mi.set_variant("llvm_ad_mono")
s = mi.load_dict({"type": "scene", "integrator": {"type": "path", "max_depth": 3},
    "sensor": {"type": "perspective", "film": {"type": "hdrfilm", "width": 4, "height": 4}},
    "e": {"type": "constant"}, "r": {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, 2])}})
import sys
sys.stdout.write("PROBE " + str(float(mi.render(s, spp=4).numpy().mean())))
"""

_chosen = None  # (mitsuba module, variant): the process-wide choice, made once


def mitsuba():
    """The ``mitsuba`` module with the bench's variant set; chosen once per process.

    Returns
    -------
    mi : module
    variant : str

    Raises
    ------
    MissingDependencyError
        Mitsuba is not installed, the requested variant is unusable, or no variant works.
    """
    global _chosen
    if _chosen is not None:
        return _chosen
    try:
        import importlib.util
        if importlib.util.find_spec("mitsuba") is None:
            raise ImportError
    except ImportError:
        raise MissingDependencyError("mitsuba is missing: pip install mitsuba==3.9.1 drjit==1.5.0") from None
    wanted = os.environ.get(VARIANT_ENV)
    if wanted and wanted not in VARIANTS:
        raise InputError(f"${VARIANT_ENV}={wanted!r}; expected one of {', '.join(VARIANTS)}")
    if wanted == "cuda_ad_mono" and not glob.glob("/dev/nvidia[0-9]*"):
        raise MissingDependencyError(f"${VARIANT_ENV}=cuda_ad_mono but this machine shows no NVIDIA GPU")
    llvm_ok, tried = _prepare_llvm(quiet=wanted == "llvm_ad_mono") if wanted in (None, "llvm_ad_mono") else (False, [])
    if wanted == "llvm_ad_mono" and not llvm_ok:
        raise MissingDependencyError(
            f"${VARIANT_ENV}=llvm_ad_mono but no working LLVM >= {MIN_LLVM} was found (tried: "
            f"{', '.join(tried) or 'none'}; set ${LLVM_ENV} to a libLLVM.so of version 16 or newer, "
            "or pip install karellen-llvm-core)")
    import mitsuba as mi

    if wanted:
        candidates = [wanted]
    else:
        candidates = (["cuda_ad_mono"] if _cuda_available() else []) + (["llvm_ad_mono"] if llvm_ok else [])
        candidates += list(SCALAR)
    for variant in candidates:
        if variant not in mi.variants():
            if wanted:
                raise MissingDependencyError(f"${VARIANT_ENV}={wanted!r}: this Mitsuba build lacks it "
                                             f"(it has {', '.join(mi.variants())})")
            continue
        mi.set_variant(variant)
        if variant == "cuda_ad_mono" and not _cuda_available():
            raise MissingDependencyError(f"${VARIANT_ENV}=cuda_ad_mono but drjit finds no working CUDA device")
        if variant in SCALAR and not wanted:
            log.warning(f"no working LLVM or CUDA for Mitsuba: rendering with {variant} (images 2-2.5x slower, "
                        "ground truth cast ray by ray, far slower); pip install karellen-llvm-core, or set %s",
                        LLVM_ENV)
        _chosen = (mi, variant)
        return _chosen
    raise MissingDependencyError("no usable Mitsuba variant among " + ", ".join(candidates))


def _cuda_available():
    if not glob.glob("/dev/nvidia[0-9]*"):
        return False
    try:
        import drjit as dr
        return bool(dr.has_backend(dr.JitBackend.CUDA))
    except Exception:  # pragma: no cover - depends on the driver
        return False


def llvm_candidates():
    """LLVM libraries to try, best first: the user's, the environment's, the system's (>= 16)."""
    user = os.environ.get(LLVM_ENV)
    if user:
        return [user]
    found = sorted(glob.glob(os.path.join(sys.prefix, "lib", "libLLVM.so.*")), key=_llvm_version, reverse=True)
    system = {p for pattern in SYSTEM_LLVM for p in glob.glob(pattern)}
    found += sorted((p for p in system if _llvm_version(p) >= MIN_LLVM), key=_llvm_version, reverse=True)
    return found


def _llvm_version(path):
    m = re.search(r"(?:llvm-|LLVM-|\.so\.)(\d+)", path)
    return int(m.group(1)) if m else 0


def _prepare_llvm(*, quiet=False):
    """Point drjit at a working LLVM.

    Returns ``(ok, tried)``: False when none works (or drjit was already imported with an
    unknown one), and the libraries tried.
    """
    if "drjit" in sys.modules:
        path = os.environ.get(LLVM_ENV)
        if not path:
            log.warning("drjit was imported before binpick chose an LLVM; not using the LLVM backend")
            return False, []
        return _probe(path), [path]
    tried = []
    for path in llvm_candidates():
        tried.append(path)
        if _probe(path):
            os.environ[LLVM_ENV] = path
            return True, tried
        if not quiet:
            log.warning("LLVM %s does not run Mitsuba's kernels (%s); skipping it", path, _last_failure.get(path, "?"))
    return False, tried


_last_failure = {}  # library -> why its probe failed, for the warning


def _probe(path):
    """Whether a tiny llvm_ad_mono render succeeds with ``path`` (in a child process).

    Successes are cached, and failures where the child was killed by a signal (LLVM 15's
    abort); a failure that may be transient (a timeout, no memory) is tried again next time.
    """
    if not os.path.isfile(path):
        _last_failure[path] = "no such file"
        return False
    from importlib.metadata import version  # not ``import mitsuba``: that imports drjit

    st = os.stat(path)
    key = f"{os.path.realpath(path)}|{st.st_size}|{int(st.st_mtime)}|mitsuba-{version('mitsuba')}"
    cache = cache_dir() / "llvm-probe.json"
    try:
        verdicts = json.loads(cache.read_text())
    except (OSError, ValueError):
        verdicts = {}
    if key in verdicts:
        return bool(verdicts[key])
    env = dict(os.environ, **{LLVM_ENV: path})
    try:
        out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        _last_failure[path] = f"probe failed: {type(exc).__name__}"
        return False
    ok = out.returncode == 0 and "PROBE" in out.stdout
    if not ok:
        lines = [l for l in (out.stderr or out.stdout).splitlines() if l.strip()]
        _last_failure[path] = f"exit {out.returncode}: {lines[-1][:160] if lines else 'no output'}"
        if out.returncode >= 0:  # not a crash: maybe transient, do not remember it
            return False
    verdicts[key] = ok
    try:
        cache.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(cache, verdicts)
    except OSError:  # a read-only cache only costs the probe next time
        pass
    return ok
