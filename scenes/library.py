"""Finding parts: built-in names and user mesh files behind one call."""

import functools
import re
from pathlib import Path

from scenes import solids
from scenes.errors import InputError
from scenes.meshes import MESH_SUFFIXES, read_mesh
from scenes.part import DEFAULT_DENSITY, make_part

DEFAULT_PART = solids.DEFAULT_PART


def builtin_names():
    """Names of the built-in parts, in library order."""
    return tuple(solids.BUILTIN_DESIGNS)


def describe(name):
    """One-line description of a built-in part."""
    return solids.BUILTIN_DESIGNS[name].description


def is_mesh_path(spec):
    """Whether a ``--part`` value names a file rather than a built-in part."""
    return Path(spec).suffix.lower() in MESH_SUFFIXES or "/" in spec or "\\" in spec


def load_part(spec, *, units="mm", density=DEFAULT_DENSITY):
    """A part by built-in name or mesh path.

    Parameters
    ----------
    spec : str
        A name from :func:`builtin_names`, or the path of a mesh file.
    units : {"mm", "m"}
        Unit of a mesh file's coordinates; ignored for built-in parts (they are exact).
    density : float
        kg/m^3.

    Returns
    -------
    scenes.part.Part

    Raises
    ------
    InputError
        Unknown name, or a mesh file that fails :func:`scenes.meshes.read_mesh`.
    """
    spec = str(spec)
    if spec in solids.BUILTIN_DESIGNS:
        return _builtin(spec, float(density))
    if not is_mesh_path(spec):
        raise InputError(
            f"--part {spec!r}: not a built-in part; expected one of {', '.join(builtin_names())} "
            f"or a mesh file ({', '.join(MESH_SUFFIXES)})"
        )
    return _from_file(str(Path(spec).resolve()), units, float(density))


@functools.lru_cache(maxsize=32)
def _builtin(name, density):
    return make_part(solids.design_mesh(name), name=name, source=f"builtin:{name}", density=density)


@functools.lru_cache(maxsize=32)
def _from_file(path, units, density):
    mesh = read_mesh(path, units=units)
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", Path(path).stem)
    return make_part(mesh, name=name, source=path, density=density)
