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


STAGE_PREFIX = ".binpick-stage-"


def check_output_dir(out, *, owned):
    """Refuse an output folder whose contents are not ours; returns its resolved path.

    Parameters
    ----------
    out : path-like
        May not exist, may be empty, or may hold only files named in ``owned`` (an earlier
        output of the same command, whose files will be replaced). Anything else is refused
        so that no user file is lost; so is the current folder or one that holds it.
    owned : sequence of str
        The file names the command writes.

    Returns
    -------
    Path, absolute, symbolic links resolved.
    """
    shown = out
    out = Path(out).resolve()
    cwd = Path.cwd().resolve()
    if out == cwd or out in cwd.parents:
        raise InputError(f"--out {shown}: is the current folder or holds it; expected a folder of its own")
    if out.exists():
        if not out.is_dir():
            raise InputError(f"--out {shown}: exists and is not a folder; expected a new or earlier output folder")
        foreign = sorted(p.name for p in out.iterdir() if p.name not in owned and not p.name.startswith(STAGE_PREFIX))
        if foreign:
            more = f" and {len(foreign) - 1} more" if len(foreign) > 1 else ""
            raise InputError(
                f"--out {shown}: holds {foreign[0]!r}{more}, not written by binpick; "
                "expected a new, empty or earlier binpick output folder"
            )
    return out


@contextlib.contextmanager
def staged_output_dir(out, *, owned):
    """Write an output folder's files under temporary names and move them into place at the end.

    A new folder is built beside its final place and renamed into it. Into an existing
    (empty or earlier) folder, such as a mount point, the files are staged in a hidden
    sub-folder and each replaces its old version with an atomic rename, in the order of
    ``owned``; put the file that marks a complete output last: its old version is removed
    before anything is replaced, so an interruption leaves a folder without a marker. Files
    not in ``owned`` are never touched. Enter it before long work: a place that cannot be written fails at once.

    Parameters
    ----------
    out : path-like
        Final folder, checked with :func:`check_output_dir`.
    owned : sequence of str
        The file names the command writes, in the order they are moved into place.

    Yields
    ------
    stage : Path
        The folder to write into. On an exception (or SIGTERM turned into SystemExit) it is
        removed and ``out`` is as it was.
    """
    shown = out
    out = check_output_dir(out, owned=owned)
    try:
        if out.exists():
            for stale in out.glob(STAGE_PREFIX + "*"):  # left by a killed run
                shutil.rmtree(stale, ignore_errors=True)
            stage = Path(tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=out))
        else:
            out.parent.mkdir(parents=True, exist_ok=True)
            stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
        os.chmod(stage, 0o777 & ~_umask())
    except OSError as exc:
        raise InputError(f"--out {shown}: cannot create a folder there ({exc.strerror or exc}); "
                         "expected a writable location") from exc
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    try:
        if stage.parent != out:
            try:
                os.rename(stage, out)  # fails if out appeared meanwhile: then file by file
                return
            except OSError:
                out.mkdir(parents=True, exist_ok=True)
        # the marker of a complete output goes first, so a half-replaced folder never looks complete
        marker = out / owned[-1]
        if (stage / owned[-1]).exists() and (marker.exists() or marker.is_symlink()):
            marker.unlink()
        for name in owned:
            if (stage / name).exists():
                os.replace(stage / name, out / name)
    except OSError as exc:
        raise InputError(f"--out {shown}: cannot write there ({exc.strerror or exc}); expected a writable folder") from exc
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def cache_dir():
    """Folder for derived data (convex decompositions, symmetry results).

    ``$BINPICK_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/binpick`` or ``~/.cache/binpick``.
    """
    env = os.environ.get("BINPICK_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "binpick"
