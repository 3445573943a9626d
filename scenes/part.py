"""A part: a validated solid re-centred on its centre of mass, with faces and symmetries."""

import hashlib
from dataclasses import dataclass

import numpy as np
import trimesh

from scenes.errors import InputError
from scenes.faces import segment_faces
from scenes.symmetry import detect_symmetry
from scenes.tolerances import DEFAULT_TOLERANCES
from scenes.transforms import make_transform

DEFAULT_DENSITY = 2700.0  # kg/m^3, aluminium


@dataclass(frozen=True, eq=False)
class Part:
    """One part type of the bench.

    The object frame has its origin at the centre of mass and the axes of the source
    (design frame or mesh file); ``T_source_obj`` maps it back to the source's frame.

    Attributes
    ----------
    name : str
        Built-in name or the mesh file's stem.
    source : str
        ``builtin:<name>`` or the mesh file's path.
    mesh : trimesh.Trimesh
        Metres, object frame. Treat as read-only.
    face_ids : (T,) int32
        CAD face of every triangle of ``mesh``.
    faces : tuple of scenes.faces.Face
    symmetry : scenes.symmetry.Symmetry
    density : float
        kg/m^3.
    T_source_obj : (4, 4) float64
    """

    name: str
    source: str
    mesh: trimesh.Trimesh
    face_ids: np.ndarray
    faces: tuple
    symmetry: object
    density: float
    T_source_obj: np.ndarray

    @property
    def volume(self):
        """Cubic metres."""
        return float(self.mesh.volume)

    @property
    def diameter(self):
        """Metres: the largest distance between two of the part's vertices (BOP's diameter)."""
        from scipy.spatial import ConvexHull
        from scipy.spatial.distance import pdist

        v = np.asarray(self.mesh.vertices, dtype=np.float64)
        return float(pdist(v[ConvexHull(v).vertices]).max())

    @property
    def mass(self):
        """Kilograms."""
        return self.volume * self.density

    @property
    def inertia(self):
        """``(3, 3) float64`` inertia tensor about the centre of mass, kg m^2, object frame."""
        return np.asarray(self.mesh.moment_inertia, dtype=np.float64) * self.density

    @property
    def principal(self):
        """Principal moments and axes of inertia.

        Returns
        -------
        moments : (3,) float64, ascending, kg m^2.
        T_obj_principal : (4, 4) float64, see :func:`principal_axes`.
        """
        return principal_axes(self.inertia)

    @property
    def extents_mm(self):
        """Axis-aligned size of the object-frame bounding box, mm, ``(3,)``."""
        return np.asarray(self.mesh.extents) * 1e3

    @property
    def radius(self):
        """Radius of the smallest origin-centred sphere holding the part, metres."""
        return float(np.max(np.linalg.norm(self.mesh.vertices, axis=1)))

    @property
    def mesh_hash(self):
        """SHA-256 of the object-frame vertices and triangles: the key of derived caches."""
        return mesh_hash(self.mesh)

    def summary(self):
        """JSON-ready description: source, mesh hash, material, size, faces, symmetry."""
        return {
            "name": self.name, "source": self.source, "mesh_sha256": self.mesh_hash,
            "density_kg_m3": self.density, "mass_kg": self.mass, "volume_m3": self.volume,
            "extents_mm": self.extents_mm.tolist(), "faces": self.face_kind_counts(),
            "T_source_obj": self.T_source_obj.tolist(), "symmetry": self.symmetry.to_dict(),
        }

    def face_kind_counts(self):
        """``{kind: count}`` of its CAD faces."""
        counts = {}
        for f in self.faces:
            counts[f.kind] = counts.get(f.kind, 0) + 1
        return counts


DEGENERATE_MOMENTS = 1e-6  # relative difference under which two principal moments count as equal


def principal_axes(inertia):
    """Principal moments and a canonical choice of principal axes.

    Parameters
    ----------
    inertia : (3, 3) array_like, symmetric.

    Returns
    -------
    moments : (3,) float64, ascending.
    T_obj_principal : (4, 4) float64; its rotation's columns are the axes, right-handed,
        each with its largest component positive. Where two moments are equal (a body of
        revolution, a square plate) any axes in their plane are principal; the eigen solver
        would pick them by rounding noise, so they are fixed from the object-frame axes
        instead, and the body frame (and so the simulation) does not depend on the last bits
        of the linear algebra library.
    """
    moments, axes = np.linalg.eigh(np.asarray(inertia, dtype=np.float64))
    scale = max(abs(moments[-1]), 1e-300)
    equal = [abs(moments[i + 1] - moments[i]) <= DEGENERATE_MOMENTS * scale for i in range(2)]
    if all(equal):
        axes = np.eye(3)
    elif any(equal):
        unique = 2 if equal[0] else 0
        a = axes[:, unique]
        a_clean = np.where(np.abs(a) < 1e-9, 0.0, np.abs(a))  # rounding noise must not pick the axis
        e = np.eye(3)[np.argmin(a_clean)]  # the object axis least aligned with the unique one
        b = e - (e @ a) * a
        b /= np.linalg.norm(b)
        pair = [b, np.cross(a, b)]
        axes = np.empty((3, 3))
        axes[:, unique] = a
        axes[:, [i for i in range(3) if i != unique]] = np.stack(pair, axis=1)
    for i in range(3):
        if axes[np.argmax(np.abs(axes[:, i])), i] < 0:
            axes[:, i] = -axes[:, i]
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    return moments, make_transform(axes, np.zeros(3))


def mesh_hash(mesh):
    """SHA-256 hex digest of a mesh's float64 vertices and int64 triangles."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype="<i8").tobytes())
    return h.hexdigest()


def make_part(mesh, *, name, source, density=DEFAULT_DENSITY, tolerances=DEFAULT_TOLERANCES):
    """Turn a validated solid into a :class:`Part`.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Metres, any frame; not modified.
    name, source : str
    density : float
        kg/m^3, positive.
    tolerances : MeshTolerances

    Returns
    -------
    Part
    """
    if not (np.isfinite(density) and density > 0):
        raise InputError(f"density {density!r}: expected a positive number of kg/m^3")
    com = np.asarray(mesh.center_mass, dtype=np.float64)
    centred = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64) - com, np.asarray(mesh.faces), process=False)
    face_ids, faces = segment_faces(centred, tolerances=tolerances)
    _, axes = np.linalg.eigh(np.asarray(centred.moment_inertia))
    symmetry = detect_symmetry(centred, faces=faces, principal_axes=axes, tolerances=tolerances)
    return Part(
        name=name, source=source, mesh=centred, face_ids=face_ids, faces=faces, symmetry=symmetry,
        density=float(density), T_source_obj=make_transform(np.eye(3), com),
    )


def surface_samples(mesh, count, *, seed=0):
    """``(points, normals)``, ``(count, 3)`` each: area-weighted samples of a mesh's surface and
    their faces' normals (the mesh's frame), the same for the same mesh, count and seed."""
    if not isinstance(count, int) or count < 1:
        raise InputError(f"count: {count!r}; expected a positive number of surface samples")
    rng = np.random.default_rng(seed)
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    k = rng.choice(len(tri), size=count, p=area / area.sum())
    r1, r2 = np.sqrt(rng.uniform(size=count)), rng.uniform(size=count)
    a, b, c = tri[k, 0], tri[k, 1], tri[k, 2]
    p = (1 - r1)[:, None] * a + (r1 * (1 - r2))[:, None] * b + (r1 * r2)[:, None] * c
    return p, np.asarray(mesh.face_normals, dtype=np.float64)[k]
