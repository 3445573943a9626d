"""Segmenting a triangle mesh into CAD faces and classifying each face's kind.

A CAD face is a maximal set of triangles connected across edges whose dihedral angle is
below the sharp-edge angle: coplanar facets, and smooth curved regions split at sharp
edges. Tangent-continuous surfaces (a fillet running into a plane) therefore form one
face, which is also what photometric stereo sees as one region.

Kinds, fitted from the triangles' normals and centroids:

========== ==========================================================
plane      every normal within ``planar_angle_deg`` of the mean normal
cylinder   every normal perpendicular to one axis (a ruled, K = 0 face)
cone       every normal at one constant, non-right angle to an axis
sphere     centroids fit ``c + r n``: convex when ``r > 0``, concave else
freeform   none of the above (tori, blends, scanned surfaces)
========== ==========================================================
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph

from scenes.tolerances import DEFAULT_TOLERANCES

FACE_KINDS = ("plane", "cylinder", "cone", "sphere", "freeform")
SLIVER_ALTITUDE = 1e-6  # a triangle lower than this x the part's diagonal is a sliver


@dataclass(frozen=True)
class Face:
    """One CAD face of a part.

    Attributes
    ----------
    id : int
        Index of the face; ``Part.face_ids`` maps each triangle to it.
    kind : str
        One of :data:`FACE_KINDS`.
    area : float
        Square metres.
    triangles : int
        Number of triangles.
    direction : tuple of 3 float
        Unit outward normal of a plane; unit axis of a cylinder or cone; ``(0, 0, 0)``
        otherwise. Object frame.
    point : tuple of 3 float
        A point on the axis of a cylinder or cone, the centre of a sphere, the area
        centroid otherwise. Metres, object frame.
    radius : float
        Metres: cylinder radius, sphere radius (negative for a concave sphere), a cone's
        mean distance from its axis; 0 otherwise.
    """

    id: int
    kind: str
    area: float
    triangles: int
    direction: tuple
    point: tuple
    radius: float

    def to_dict(self):
        return {
            "id": self.id, "kind": self.kind, "area": self.area, "triangles": self.triangles,
            "direction": list(self.direction), "point": list(self.point), "radius": self.radius,
        }


def segment_faces(mesh, *, tolerances=DEFAULT_TOLERANCES):
    """Split a mesh into CAD faces.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Watertight, consistently wound, metres.
    tolerances : MeshTolerances

    Returns
    -------
    face_ids : (T,) int32
        CAD face of every triangle; faces are numbered by their lowest triangle index.
    faces : tuple of Face
    """
    n_tri = len(mesh.faces)
    pairs = np.asarray(mesh.face_adjacency, dtype=np.int64)
    angles = np.asarray(mesh.face_adjacency_angles, dtype=np.float64)
    areas = np.asarray(mesh.area_faces, dtype=np.float64)
    # slivers (common in CAD exports) have no meaningful normal: they join a neighbour's face
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    longest = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    altitude = 2.0 * areas / np.maximum(longest, 1e-300)
    sliver = altitude < SLIVER_ALTITUDE * float(np.linalg.norm(mesh.extents))
    is_sliver = sliver.copy()
    proper = ~sliver[pairs[:, 0]] & ~sliver[pairs[:, 1]]
    smooth = pairs[proper & (angles < np.deg2rad(tolerances.sharp_angle_deg))]
    graph = scipy.sparse.coo_matrix(
        (np.ones(len(smooth)), (smooth[:, 0], smooth[:, 1])), shape=(n_tri, n_tri)
    )
    _, labels = scipy.sparse.csgraph.connected_components(graph, directed=False)
    for _ in range(int(sliver.sum())):  # hand each sliver the label of a proper neighbour
        pending = np.flatnonzero(sliver)
        if len(pending) == 0:
            break
        for t in pending:
            rows = pairs[(pairs[:, 0] == t) | (pairs[:, 1] == t)]
            others = [int(o) for o in rows.ravel() if o != t and not sliver[o]]
            if others:
                labels[t] = labels[max(others, key=lambda o: (areas[o], -o))]
                sliver[t] = False
    # renumber by first appearance so ids do not depend on the graph library's order
    _, first = np.unique(labels, return_index=True)
    order = np.argsort(first)
    remap = np.empty(labels.max() + 1, dtype=np.int32)
    remap[np.unique(labels)[order]] = np.arange(len(order), dtype=np.int32)
    face_ids = remap[labels]

    normals = np.asarray(mesh.face_normals, dtype=np.float64)
    centroids = np.asarray(mesh.triangles_center, dtype=np.float64)
    proper = ~is_sliver
    faces = tuple(
        _classify(i, normals[(face_ids == i) & proper], centroids[(face_ids == i) & proper],
                  areas[(face_ids == i) & proper], tolerances, triangles=int(np.sum(face_ids == i)))
        for i in range(len(order))
    )
    return face_ids, faces


def _classify(face_id, n, c, w, tol, *, triangles):
    """Fit a kind to one face from its (non-degenerate) triangle normals ``n``, centroids
    ``c`` and areas ``w``; ``triangles`` counts all of its triangles."""
    area = float(w.sum())
    if not area > 0:  # only degenerate triangles: nothing to fit
        return Face(id=face_id, kind="freeform", area=0.0, triangles=triangles, direction=(0.0, 0.0, 0.0),
                    point=(0.0, 0.0, 0.0), radius=0.0)
    wn = w / area
    centroid = tuple(float(v) for v in wn @ c)
    mean_n = wn @ n
    base = dict(id=face_id, area=area, triangles=triangles)
    if np.linalg.norm(mean_n) > 1e-12:
        u = mean_n / np.linalg.norm(mean_n)
        if np.min(n @ u) >= np.cos(np.deg2rad(tol.planar_angle_deg)):
            return Face(kind="plane", direction=tuple(float(v) for v in u), point=centroid, radius=0.0, **base)

    # axis that makes n . a most nearly constant: smallest eigenvector of the normals' covariance
    d = n - mean_n
    cov = (d * wn[:, None]).T @ d
    evals, evecs = np.linalg.eigh(cov)
    axis = _canonical_sign(evecs[:, 0])
    cos_a = n @ axis
    if np.ptp(np.arcsin(np.clip(cos_a, -1, 1))) <= np.deg2rad(tol.axis_angle_deg) and len(w) >= 3:
        kind = "cylinder" if np.max(np.abs(cos_a)) < np.sin(np.deg2rad(tol.axis_angle_deg)) else "cone"
        point, radius = _fit_axis_point(c, n, axis, wn)
        return Face(kind=kind, direction=tuple(float(v) for v in axis), point=point, radius=radius, **base)

    # sphere: c_i = centre + r n_i, linear least squares in (centre, r)
    A = np.zeros((3 * len(w), 4))
    A[:, :3] = np.tile(np.eye(3), (len(w), 1))
    A[:, 3] = n.ravel()
    sw = np.repeat(np.sqrt(wn), 3)
    sol, *_ = np.linalg.lstsq(A * sw[:, None], c.ravel() * sw, rcond=None)
    centre, r = sol[:3], sol[3]
    resid = np.linalg.norm(c - centre - r * n, axis=1)
    if abs(r) > 1e-9 and np.max(resid) <= tol.sphere_rel_residual * abs(r):
        return Face(kind="sphere", direction=(0.0, 0.0, 0.0), point=tuple(float(v) for v in centre),
                    radius=float(r), **base)
    return Face(kind="freeform", direction=(0.0, 0.0, 0.0), point=centroid, radius=0.0, **base)


def _fit_axis_point(c, n, axis, wn):
    """Point on a cylinder/cone axis nearest the origin and the mean radius to it."""
    # project onto the plane normal to the axis; the axis point p satisfies c - r n ~ p there
    P = np.eye(3) - np.outer(axis, axis)
    cp, npj = c @ P, n @ P
    A = np.zeros((3 * len(wn), 4))
    A[:, :3] = np.tile(P, (len(wn), 1))
    A[:, 3] = npj.ravel()
    sw = np.repeat(np.sqrt(wn), 3)
    sol, *_ = np.linalg.lstsq(A * sw[:, None], cp.ravel() * sw, rcond=None)
    point = P @ sol[:3]
    radius = float(np.abs(sol[3]))
    return tuple(float(v) for v in point), radius


def _canonical_sign(v):
    """Flip ``v`` so that its largest-magnitude component is positive."""
    return v if v[np.argmax(np.abs(v))] > 0 else -v
