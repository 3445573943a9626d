"""Reading user meshes: formats, units and validation.

A mesh file becomes a part only if it is a closed, consistently wound solid of plausible
size. Every defect raises :class:`scenes.errors.InputError` naming the file and the
defect, in one line.
"""

from pathlib import Path

import numpy as np
import trimesh

from scenes.errors import InputError
from scenes.tolerances import DEFAULT_TOLERANCES

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".glb", ".gltf", ".off")
UNITS = {"mm": 1e-3, "m": 1.0}


def read_mesh(path, *, units="mm", tolerances=DEFAULT_TOLERANCES):
    """Read and validate a mesh file.

    Parameters
    ----------
    path : path-like
        STL, OBJ, PLY, GLB/GLTF or OFF. A multi-object file is merged into one mesh.
    units : {"mm", "m"}
        Unit of the file's coordinates.
    tolerances : MeshTolerances
        ``min_size_m`` / ``max_size_m`` bound the plausible part size.

    Returns
    -------
    mesh : trimesh.Trimesh
        Vertices in metres, the file's own frame.

    Raises
    ------
    InputError
        Missing file, unknown format, unreadable, wrong units or not a valid solid.
    """
    path = Path(path)
    if units not in UNITS:
        raise InputError(f"--units {units!r}: expected one of {', '.join(UNITS)}")
    if not path.is_file():
        raise InputError(f"mesh file {path}: not found; expected an existing STL, OBJ, PLY or GLB file")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise InputError(
            f"mesh file {path}: unknown format {path.suffix!r}; expected one of {', '.join(MESH_SUFFIXES)}"
        )
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for broken files
        raise InputError(f"mesh file {path}: cannot be read ({type(exc).__name__}: {exc})".splitlines()[0]) from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InputError(f"mesh file {path}: holds no triangles; expected a closed triangle mesh")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.all(np.isfinite(vertices)):
        raise InputError(f"mesh file {path}: has NaN or infinite vertex coordinates; expected finite numbers")
    mesh = trimesh.Trimesh(vertices * UNITS[units], np.asarray(loaded.faces, dtype=np.int64), process=True)
    validate_solid(mesh, name=f"mesh file {path}", units=units, tolerances=tolerances)
    return mesh


def validate_solid(mesh, *, name, units="m", tolerances=DEFAULT_TOLERANCES):
    """Check that ``mesh`` (metres) is a closed, outward-wound solid of plausible size.

    Raises
    ------
    InputError
        Naming ``name`` and the first defect found.
    """
    if len(mesh.faces) < 4:
        raise InputError(f"{name}: has {len(mesh.faces)} non-degenerate triangles; expected a closed solid")
    size = float(np.max(mesh.extents))
    if not tolerances.min_size_m <= size <= tolerances.max_size_m:
        shown = size / UNITS[units]
        raise InputError(
            f"{name}: is {shown:.6g} {units} across with --units {units}, i.e. {size * 1e3:.6g} mm; "
            f"expected a part {tolerances.min_size_m * 1e3:g}-{tolerances.max_size_m * 1e3:g} mm across "
            "(wrong --units?)"
        )
    if not mesh.is_watertight:
        open_edges = _open_edge_count(mesh)
        raise InputError(f"{name}: is not watertight ({open_edges} open or non-manifold edges); expected a closed solid")
    if not mesh.is_winding_consistent:
        raise InputError(f"{name}: has inconsistent triangle winding; expected every triangle wound the same way")
    volume = float(mesh.volume)
    if not volume > 0:
        raise InputError(
            f"{name}: has volume {volume:.3g} m^3; expected a positive volume (inside-out triangles?)"
        )
    if mesh.body_count != 1:
        raise InputError(f"{name}: has {mesh.body_count} separate bodies; expected one connected part")


def _open_edge_count(mesh):
    edges = np.sort(np.asarray(mesh.edges), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int(np.sum(counts != 2))
