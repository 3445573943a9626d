"""Rotational symmetries of a part: discrete rotation groups and continuous axes.

A rotation ``R`` about the centre of mass is a symmetry when every point sampled on the
surface, rotated by ``R``, lies on the surface again (within
``MeshTolerances.symmetry_rel_tol`` times the part diameter). Candidate axes are the
principal axes of inertia (every symmetry axis of a rigid body is one, or lies in a
degenerate principal plane), the normals of planar faces and the axes of cylindrical
faces. For each axis the largest n-fold rotation (n <= 12) is kept; an axis that passes
three unrelated angles is continuous. The discrete group is the closure of the accepted
generators.

The result is stored BOP-style: ``discrete`` holds the non-identity rotations,
``continuous`` the unit axes through the centre of mass.
"""

from dataclasses import dataclass

import numpy as np
import scipy.spatial

from scenes.tolerances import DEFAULT_TOLERANCES
from scenes.transforms import axis_angle_matrix

MAX_ORDER = 12
_CONTINUOUS_TEST_ANGLES = (0.9, 2.1, 3.7)


@dataclass(frozen=True)
class Symmetry:
    """Symmetries of a part about its centre of mass, in the object frame.

    Attributes
    ----------
    discrete : tuple of (3, 3) ndarray
        Non-identity rotations ``R`` with ``R @ part == part``.
    continuous : tuple of (3,) ndarray
        Unit axes about which every rotation is a symmetry.
    """

    discrete: tuple = ()
    continuous: tuple = ()

    @property
    def label(self):
        """Short name: ``none``, ``C2``, ``C4``, ``D2`` ..., ``continuous``, ``continuous+flip``."""
        if self.continuous:
            return "continuous+flip" if self.discrete else "continuous"
        n = len(self.discrete) + 1
        if n == 1:
            return "none"
        orders = [_order(R) for R in self.discrete]
        if max(orders) == n:
            return f"C{n}"
        if n % 2 == 0 and max(orders) == n // 2 and orders.count(2) >= n // 2:
            return f"D{n // 2}"
        return f"{n} rotations"

    def rotations(self, *, continuous_step_deg=10.0):
        """All symmetry rotations, identity first, continuous axes sampled every step.

        Returns
        -------
        R : (K, 3, 3) float64
        """
        group = [np.eye(3)] + [np.asarray(R) for R in self.discrete]
        for axis in self.continuous:
            steps = np.deg2rad(np.arange(0.0, 360.0, continuous_step_deg))
            group = [axis_angle_matrix(axis, a) @ G for a in steps for G in group]
        return np.stack(group)

    def to_dict(self):
        return {
            "label": self.label,
            "discrete": [np.asarray(R).tolist() for R in self.discrete],
            "continuous": [np.asarray(a).tolist() for a in self.continuous],
        }

    @classmethod
    def from_dict(cls, d):
        return cls(
            discrete=tuple(np.asarray(R, dtype=np.float64) for R in d["discrete"]),
            continuous=tuple(np.asarray(a, dtype=np.float64) for a in d["continuous"]),
        )


def detect_symmetry(mesh, *, faces=(), principal_axes=None, tolerances=DEFAULT_TOLERANCES, seed=0):
    """Find the rotational symmetries of a mesh centred on its centre of mass.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Watertight, metres, centre of mass at the origin.
    faces : sequence of scenes.faces.Face
        Its CAD faces; plane normals and cylinder axes become candidate axes.
    principal_axes : (3, 3) array_like, optional
        Principal axes of inertia as columns.
    tolerances : MeshTolerances
    seed : int
        Seed of the surface sampling; the result does not depend on it for a clean part.

    Returns
    -------
    Symmetry
    """
    rng = np.random.default_rng(seed)
    diameter = float(np.linalg.norm(mesh.extents))
    tol = tolerances.symmetry_rel_tol * diameter
    dense = _sample_surface(mesh, 40000, rng)
    probe = _sample_surface(mesh, 1500, rng)
    tree = scipy.spatial.cKDTree(dense)
    spacing = np.sqrt(mesh.area / len(dense))
    coarse_tol = max(tol, 3.0 * spacing)

    def is_symmetry(R):
        d, _ = tree.query(probe @ R.T, distance_upper_bound=4 * coarse_tol)
        if not np.all(d <= coarse_tol):
            return False
        # exact check: distance of rotated probe points to the true surface
        _, dist, _ = mesh.nearest.on_surface(probe[:400] @ R.T)
        return bool(np.max(dist) <= tol)

    continuous, generators = [], []
    for axis in _candidate_axes(faces, principal_axes):
        if any(abs(axis @ c) > np.cos(np.deg2rad(2.0)) for c in continuous):
            continue
        if all(is_symmetry(axis_angle_matrix(axis, a)) for a in _CONTINUOUS_TEST_ANGLES):
            continuous.append(axis)
            continue
        for n in range(MAX_ORDER, 1, -1):
            R = axis_angle_matrix(axis, 2 * np.pi / n)
            if is_symmetry(R):
                generators.append(R)
                break
    if continuous:
        # keep only flips (2-fold axes perpendicular to the continuous axis)
        generators = [R for R in generators if _order(R) == 2
                      and abs(_rotation_axis(R) @ continuous[0]) < np.sin(np.deg2rad(2.0))][:1]
    group = _closure(generators)
    return Symmetry(discrete=tuple(group[1:]), continuous=tuple(continuous))


def _sample_surface(mesh, count, rng):
    """Area-uniform points on the surface, ``(count, 3)`` float64, drawn with ``rng``."""
    areas = np.asarray(mesh.area_faces, dtype=np.float64)
    tri = rng.choice(len(areas), size=count, p=areas / areas.sum())
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = np.asarray(mesh.triangles, dtype=np.float64)[tri]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])


def _candidate_axes(faces, principal_axes):
    cands = []
    if principal_axes is not None:
        cands += [np.asarray(principal_axes, dtype=np.float64)[:, i] for i in range(3)]
    for f in sorted(faces, key=lambda f: -f.area):
        if f.kind in ("plane", "cylinder", "cone"):
            cands.append(np.asarray(f.direction, dtype=np.float64))
    unique = []
    for a in cands:
        a = a / np.linalg.norm(a)
        if all(abs(a @ b) < np.cos(np.deg2rad(2.0)) for b in unique):
            unique.append(a)
    return unique


def _closure(generators, limit=120):
    group = [np.eye(3)]
    frontier = list(generators)
    while frontier and len(group) < limit:
        R = frontier.pop()
        if any(np.allclose(R, G, atol=1e-6) for G in group):
            continue
        group.append(R)
        frontier.extend(R @ G for G in list(group))
        frontier.extend(G @ R for G in generators)
    return group


def _order(R, max_order=MAX_ORDER * 2):
    P = np.asarray(R)
    for k in range(1, max_order + 1):
        if np.allclose(P, np.eye(3), atol=1e-6):
            return k
        P = P @ R
    return 0


def _rotation_axis(R):
    w, v = np.linalg.eig(np.asarray(R))
    a = np.real(v[:, np.argmin(np.abs(w - 1.0))])
    return a / np.linalg.norm(a)
