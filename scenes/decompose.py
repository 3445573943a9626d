"""Convex decomposition of parts for collision, with CoACD, cached on disk.

A single convex hull fills a part's holes, so a pile of holed blocks would never
interlock and a bolt could never pass through a bore. CoACD (approximate convex
decomposition) keeps holes open. Results are cached by mesh hash and settings in
``scenes.files.cache_dir() / "coacd"`` as Wavefront OBJ files with one object per hull,
which pybullet loads directly as a compound of convex hulls. The cache is always read
back, so a first run and a cached run see the same hulls bit for bit. Hulls are shrunk by
pybullet's collision margin (see :class:`DecompositionSettings`).

The built-in parts' decompositions at the default settings ship with the package
(:data:`SHIPPED`, written by ``python -m scenes.decompose --ship``): CoACD takes 5-75 s per
part on a 2-core machine (knob_plate the longest), which a fresh machine would otherwise pay
on its first pile. A shipped file is used only where its name (mesh hash and settings) matches.
"""

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.optimize
import scipy.spatial

from scenes.errors import InputError, MissingDependencyError
from scenes.files import atomic_write_text, cache_dir
from scenes.part import mesh_hash

log = logging.getLogger(__name__)
SHIPPED = Path(__file__).parent / "hulls"  # the built-in parts' decompositions at the default settings


@dataclass(frozen=True)
class DecompositionSettings:
    """CoACD settings. ``threshold`` is CoACD's concavity threshold (0.01-1, smaller =
    finer); ``max_hulls`` caps the number of hulls; ``seed`` makes CoACD repeatable.
    ``margin`` (metres) is the collision margin pybullet wraps around every convex hull
    (``GEOM_MESH``: 1 mm); each hull is shrunk by it, so that the inflated hull's surface is
    the part's surface and resting parts touch where their meshes touch."""

    threshold: float = 0.05
    max_hulls: int = 12
    seed: int = 0
    margin: float = 0.001

    @property
    def key(self):
        return f"t{self.threshold:g}-h{self.max_hulls}-s{self.seed}-m{self.margin:g}b"


def hull_file(mesh, *, settings=DecompositionSettings(), folder=None):
    """Path of the cached OBJ holding the convex decomposition of ``mesh``, made if missing.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Metres, the frame the hulls should be in (a part's object frame).
    settings : DecompositionSettings
    folder : path-like, optional
        Cache folder; default ``cache_dir() / "coacd"``, after the shipped decompositions
        (:data:`SHIPPED`).

    Returns
    -------
    Path
    """
    name = f"{mesh_hash(mesh)[:32]}-{settings.key}.obj"
    if folder is None and (SHIPPED / name).is_file():
        return SHIPPED / name
    folder = Path(folder) if folder is not None else cache_dir() / "coacd"
    path = folder / name
    if path.is_file():
        return path
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cache folder {folder}: cannot be created ({exc.strerror or exc}); "
                         "expected a writable folder (set BINPICK_CACHE_DIR)") from exc
    log.info("convex decomposition of a %d-triangle mesh with CoACD: first use, can take a minute, cached afterwards",
             len(mesh.faces))
    hulls = [shrink_hull(v, settings.margin) for v in _run_coacd(mesh, settings)]
    atomic_write_text(path, _hulls_to_obj(hulls))
    log.info("convex decomposition: %d hulls cached in %s", len(hulls), path)
    return path


def read_hulls(path):
    """Hulls of a decomposition OBJ.

    Returns
    -------
    list of (vertices (V, 3) float64 metres, triangles (F, 3) int64)
    """
    hulls, verts = [], []
    current = None
    for line in Path(path).read_text().splitlines():
        if line.startswith("o "):
            current = []
            hulls.append(current)
        elif line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f ") and current is not None:
            current.append([int(x) - 1 for x in line.split()[1:4]])
    verts = np.asarray(verts, dtype=np.float64)
    out = []
    for tris in hulls:
        tris = np.asarray(tris, dtype=np.int64)
        used = np.unique(tris)
        remap = np.full(len(verts), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        out.append((verts[used], remap[tris]))
    return out


def shrink_hull(vertices, margin):
    """Move every face of a convex hull inward by ``margin``.

    Parameters
    ----------
    vertices : (V, 3) float64, metres; their convex hull is the hull.
    margin : float, metres. A hull whose inscribed radius is under 4/3 x margin is shrunk
        by three quarters of that radius instead, so it never vanishes.

    Returns
    -------
    vertices : (V', 3) float64, triangles : (F, 3) int64 of the shrunk hull.
    """
    hull = scipy.spatial.ConvexHull(vertices)
    # one half-space per face plane (Qhull repeats a plane for each of its triangles)
    planes = np.unique(np.round(hull.equations, 9), axis=0)
    A, b = planes[:, :3], planes[:, 3]  # A x + b <= 0 inside, |A| = 1
    # Chebyshev centre: the deepest interior point and its distance to the faces
    res = scipy.optimize.linprog(
        c=[0, 0, 0, -1], A_ub=np.c_[A, np.ones(len(A))], b_ub=-b, bounds=[(None, None)] * 3 + [(0, None)],
    )
    centre, radius = res.x[:3], res.x[3]
    offset = min(margin, 0.75 * radius)
    unshrunk = np.asarray(vertices, dtype=np.float64), hull.simplices.astype(np.int64)
    if not res.success or offset <= 0:
        return unshrunk
    try:
        shrunk = scipy.spatial.HalfspaceIntersection(np.c_[A, b + offset], centre).intersections
        # where more than three planes meet, the intersection repeats a corner: merge them
        tol = 1e-6 * float(np.ptp(shrunk, axis=0).max())
        _, keep = np.unique(np.round(shrunk / tol), axis=0, return_index=True)
        shrunk = shrunk[np.sort(keep)]
        inner = scipy.spatial.ConvexHull(shrunk)
    except (scipy.spatial.QhullError, ValueError):  # a hull too thin to shrink: keep it whole
        return unshrunk
    used = np.unique(inner.simplices)
    remap = np.full(len(shrunk), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    tris = remap[inner.simplices]
    # outward winding: each triangle's normal points away from the centre
    v = shrunk[used]
    n = np.cross(v[tris[:, 1]] - v[tris[:, 0]], v[tris[:, 2]] - v[tris[:, 0]])
    flip = np.einsum("ij,ij->i", n, v[tris[:, 0]] - centre) < 0
    tris[flip] = tris[flip][:, ::-1]
    return v, tris


def _run_coacd(mesh, settings):
    try:
        import coacd
    except ImportError as exc:
        raise MissingDependencyError("coacd is missing: pip install coacd") from exc
    coacd.set_log_level("error")
    cmesh = coacd.Mesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64))
    hulls = coacd.run_coacd(cmesh, threshold=settings.threshold, max_convex_hull=settings.max_hulls,
                            seed=settings.seed)
    if not hulls:
        raise InputError("convex decomposition: CoACD returned no hulls; expected a closed solid")
    return [np.asarray(v, dtype=np.float64) for v, _ in hulls]


def _hulls_to_obj(hulls):
    lines, base = ["# binpick convex decomposition (CoACD), metres, object frame"], 1
    for i, (v, f) in enumerate(hulls):
        lines.append(f"o hull_{i}")
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
        lines += [f"f {a + base} {b + base} {c + base}" for a, b, c in f.tolist()]
        base += len(v)
    return "\n".join(lines) + "\n"


def ship():
    """Write the built-in parts' decompositions at the default settings into :data:`SHIPPED`
    (those already there are kept), and remove the files no built-in part names any more."""
    from scenes.library import builtin_names, load_part

    names = set()
    for part in builtin_names():
        names.add(hull_file(load_part(part).mesh, folder=SHIPPED).name)
    for stale in SHIPPED.glob("*.obj"):
        if stale.name not in names:
            stale.unlink()
    return sorted(names)


if __name__ == "__main__":
    import sys

    if sys.argv[1:] != ["--ship"]:
        sys.exit("usage: python -m scenes.decompose --ship")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    log.info("shipped in %s: %s", SHIPPED, ", ".join(ship()))
