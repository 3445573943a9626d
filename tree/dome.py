"""Viewer directions: the face centres of the dodecahedral geodesic dome, and its subdivisions.

The paper samples viewer directions at the 60 face centres of the one-frequency dodecahedral
geodesic dome: the pentakis dodecahedron, each of the dodecahedron's 12 pentagons raised into
5 triangles to an apex on the sphere. Its 60 faces are congruent and neighbouring centres lie
22-24 deg apart. Subdividing each triangle into four (edge midpoints pushed to the sphere)
gives the finer tessellations used inside a shape group: 240 faces about 11 deg apart, 960
about 6 deg apart.

Directions are unit vectors in the object frame, pointing from the object to the viewer.
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError

PHI = (1 + 5**0.5) / 2


@dataclass(frozen=True, eq=False)
class Dome:
    """A triangulated unit sphere.

    Attributes
    ----------
    vertices : (V, 3) float64
        Unit vectors.
    triangles : (F, 3) int64
        Vertex indices, counter-clockwise seen from outside.
    """

    vertices: np.ndarray
    triangles: np.ndarray

    @property
    def centres(self):
        """``(F, 3) float64``: unit face centres (normalised mean of each triangle's corners), the
        viewer directions."""
        c = self.vertices[self.triangles].mean(axis=1)
        return c / np.linalg.norm(c, axis=1, keepdims=True)

    @property
    def solid_angles(self):
        """``(F,) float64``: steradians of each face (sums to 4 pi)."""
        a, b, c = (self.vertices[self.triangles[:, k]] for k in range(3))
        num = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c)))
        den = 1 + np.einsum("ij,ij->i", a, b) + np.einsum("ij,ij->i", b, c) + np.einsum("ij,ij->i", c, a)
        return 2 * np.arctan2(num, den)

    def neighbours(self):
        """``(F, 3) int64``: the faces sharing each face's three edges."""
        edges = {}
        for f, tri in enumerate(self.triangles):
            for k in range(3):
                key = tuple(sorted((int(tri[k]), int(tri[(k + 1) % 3]))))
                edges.setdefault(key, []).append(f)
        out = np.full((len(self.triangles), 3), -1, dtype=np.int64)
        fill = np.zeros(len(self.triangles), dtype=int)
        for faces in edges.values():
            if len(faces) == 2:
                a, b = faces
                out[a, fill[a]], out[b, fill[b]] = b, a
                fill[a] += 1
                fill[b] += 1
        return out

    def nearest(self, directions):
        """``(N,) int64``: the face whose centre is nearest each of ``directions`` ((N, 3))."""
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        return np.argmax(d @ self.centres.T, axis=1)


def dodecahedral_dome(subdivisions=0):
    """The one-frequency dodecahedral geodesic dome (60 faces), subdivided ``subdivisions`` times
    (each triangle into four: 240, 960, ... faces).

    Returns
    -------
    Dome
    """
    if not isinstance(subdivisions, int) or not 0 <= subdivisions <= 4:
        raise InputError(f"subdivisions: {subdivisions!r}; expected an integer from 0 to 4")
    # Dodecahedron: 20 vertices; its 12 face centres are the icosahedron's vertices.
    dodeca = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    for a in (-1, 1):
        for b in (-1, 1):
            dodeca += [(0, a / PHI, b * PHI), (a / PHI, b * PHI, 0), (a * PHI, 0, b / PHI)]
    dodeca = np.array(dodeca, dtype=np.float64)
    dodeca /= np.linalg.norm(dodeca, axis=1, keepdims=True)
    apexes = []
    for a in (-1, 1):
        for b in (-1, 1):
            apexes += [(0, a * PHI, b), (b, 0, a * PHI), (a * PHI, b, 0)]
    apexes = np.array(apexes, dtype=np.float64)
    apexes /= np.linalg.norm(apexes, axis=1, keepdims=True)
    vertices = np.concatenate([dodeca, apexes])
    triangles = []
    for k, apex in enumerate(apexes):
        ring = np.argsort(-(dodeca @ apex))[:5]  # the pentagon's five corners
        # order them around the apex
        e1 = np.cross(apex, [0.0, 0.0, 1.0] if abs(apex[2]) < 0.9 else [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(apex, e1)
        angle = np.arctan2(dodeca[ring] @ e2, dodeca[ring] @ e1)
        ring = ring[np.argsort(angle)]
        for i in range(5):
            triangles.append((20 + k, ring[i], ring[(i + 1) % 5]))
    dome = Dome(vertices, np.array(triangles, dtype=np.int64))
    dome = _outward(dome)
    for _ in range(subdivisions):
        dome = _subdivide(dome)
    return dome


def _outward(dome):
    tri = dome.triangles.copy()
    a, b, c = (dome.vertices[tri[:, k]] for k in range(3))
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a + b + c) < 0
    tri[inward] = tri[inward][:, [0, 2, 1]]
    return Dome(dome.vertices, tri)


def _subdivide(dome):
    vertices = [v for v in dome.vertices]
    midpoint = {}

    def mid(i, j):
        key = (min(i, j), max(i, j))
        if key not in midpoint:
            m = dome.vertices[i] + dome.vertices[j]
            vertices.append(m / np.linalg.norm(m))
            midpoint[key] = len(vertices) - 1
        return midpoint[key]

    triangles = []
    for a, b, c in dome.triangles:
        ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
        triangles += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
    return Dome(np.array(vertices), np.array(triangles, dtype=np.int64))


def viewer_frame(direction, *, up=None):
    """``(3, 3) float64`` R_cam_obj of a viewer looking at the object from ``direction``.

    The camera frame is OpenCV's (x right, y down, z forward): z = -direction. ``up`` (object
    frame) fixes the rotation about it: the image's -y points along its projection; by default
    the object's z axis, or its y axis when looking along z.
    """
    d = np.asarray(direction, dtype=np.float64).reshape(3)
    n = np.linalg.norm(d)
    if not np.isfinite(n) or n < 1e-12:
        raise InputError(f"direction: {d.tolist()!r}; expected a non-zero vector")
    z = -d / n
    if up is None:
        up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    up = np.asarray(up, dtype=np.float64)
    y = -(up - (up @ z) * z)
    if np.linalg.norm(y) < 1e-9:
        raise InputError(f"up: {up.tolist()!r}; expected a direction not along the view")
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    return np.stack([x, y, z])
