"""Atomic file writing: an interrupted run never leaves a half-written file or folder."""

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from scenes.errors import InputError


def atomic_write_bytes(path, data):
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file normal permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_text(path, text):
    """Write a text file atomically (UTF-8)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path, obj):
    """Write ``obj`` as indented JSON atomically. Floats are written with ``repr``, so they
    read back bit-for-bit."""
    atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_output_dir(out, *, marker):
    """Refuse an output folder that would overwrite something not ours; returns ``Path(out)``.

    Call it before long work so a bad ``--out`` fails at once.
    """
    out = Path(out)
    if out.exists():
        if not out.is_dir():
            raise InputError(f"--out {out}: exists and is not a folder; expected a new or earlier output folder")
        if any(out.iterdir()) and not (out / marker).exists():
            raise InputError(
                f"--out {out}: folder is not empty and holds no {marker}; "
                "expected a new, empty or earlier binpick output folder"
            )
    return out


@contextlib.contextmanager
def staged_output_dir(out, *, marker):
    """Build an output folder under a temporary name and move it into place on success.

    Parameters
    ----------
    out : path-like
        Final folder. It may not exist, may be empty, or may be an earlier output of the
        same kind (it holds ``marker``); anything else is refused so no user file is lost.
    marker : str
        A file name every output of this kind contains.

    Yields
    ------
    stage : Path
        The folder to write into. On an exception it is removed and ``out`` is untouched.
    """
    out = check_output_dir(out, marker=marker)
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    os.chmod(stage, 0o777 & ~_umask())
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        os.replace(out, old)
    os.replace(stage, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def cache_dir():
    """Folder for derived data (convex decompositions, symmetry results).

    ``$BINPICK_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/binpick`` or ``~/.cache/binpick``.
    """
    env = os.environ.get("BINPICK_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "binpick"
