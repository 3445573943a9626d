"""The edge distribution of a region, and the search for it in an edge map (the paper's A6/A7).

A region symmetric about its mass centre (a rectangle, a disc) gives its rotation only up to a
half turn: its face shape ``d(theta)`` and its skew look the same both ways. The paper settles it
with "prominent edges" of the work model, stored relative to the face's mass centre and inertia
axis, converted into the image through the affine matrix and searched for on the edge map at
the predicted places and directions under both rotations (its Fig. 4b). Here:

- :func:`edge_distribution` describes the edge pixels around a region in the region's face
  plane: metres from its mass centre along its axis and across it, and the angle of the edge
  line from the axis (modulo pi); the affine matrix is :func:`vision.features.deskew` of the
  region's mean normal (orthographic, as everywhere in the features);
- :func:`half_turn_edges` keeps the edges that tell the two rotations apart: those whose
  point reflection through the mass centre has no edge of the same direction nearby;
- :func:`edge_support` is the fraction of such edges found on an observed edge map at the
  places and directions one rotation predicts, and :func:`choose_by_edges` compares the
  candidates (both ends of the axis, of each work-model region the region may be).

What is seen around a face changes across a representative attitude's range of directions
(a side face turns away), so the work model holds an :class:`EdgeModels`: one distribution per
direction of the range, each kept to the edges found under at least two of three rotations
about the view (the lights turn with the viewer, and move shading edges and shadows). Each
end of the axis is searched for with the distribution of its own viewer direction.

The compiler (:mod:`tree.compile`) describes its work models and measures the rule with these
functions on synthetic edge maps; the recognizer calls the same ones on a scene's edge map.
Edge directions are those of :class:`vision.edges.EdgeMap`: the brightness gradient,
``atan2(dv, du)``, perpendicular to the edge line, read modulo pi.
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError
from vision.features import deskew

ANGLE_TOLERANCE_DEG = 20.0  # an observed edge agrees with a predicted one within this angle
SEARCH_RADIUS_PX = 2  # and within this many pixels of the predicted place
DECISIVE = 0.1  # choose_by_edges decides only when the best support beats its rivals' by this
MIN_EDGES = 10  # a candidate with fewer half-turn edges to search for has no support (NaN)
DISTINCT_DEG = 5.0  # candidates nearer each other than this are one attitude, not rivals


@dataclass(frozen=True, eq=False)
class EdgeDistribution:
    """Edge points of a region, in its face plane.

    Attributes
    ----------
    points : (N, 2) float64
        Metres from the region's mass centre: along its axis, and across it (the axis turned
        by +90 deg in the plane, towards the image's +v for an axis along +u).
    tangents : (N,) float64
        Radians in [0, pi): the edge line's direction from the axis, in the plane.
    """

    points: np.ndarray
    tangents: np.ndarray

    def __len__(self):
        return len(self.tangents)

    def to_array(self):
        """``(3 N,) float64``: ``[x, y, tangent]`` per point, flattened (a work model entry),
        rounded to a micrometre and 1e-4 rad (far below a pixel; it keeps tree files small)."""
        return np.column_stack([np.round(self.points, 6), np.round(self.tangents, 4)]).ravel()

    @classmethod
    def from_array(cls, a):
        """The inverse of :meth:`to_array`."""
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        return cls(a[:, :2].copy(), a[:, 2].copy())


def _frame(normal, pixel, axis):
    """``(A, E)``: ``A`` (2, 2) takes image offsets (pixels) to face-plane offsets (metres, the
    image's axes stretched); the rows of ``E`` are the plane's unit axis and cross directions."""
    if not (np.isfinite(pixel) and pixel > 0):
        raise InputError(f"pixel: {pixel!r}; expected metres per pixel > 0")
    A = deskew(normal) * float(pixel)
    e0 = A @ np.array([np.cos(axis), np.sin(axis)])
    e0 /= np.linalg.norm(e0)
    return A, np.stack([e0, [-e0[1], e0[0]]])


def _check_map(edges, direction):
    e = np.asarray(edges)
    d = np.asarray(direction)
    if e.ndim != 2 or e.dtype != bool or d.shape != e.shape:
        raise InputError(f"edges {e.dtype} {e.shape}, direction {d.shape}: expected an (H, W) bool edge map and "
                         "its (H, W) gradient directions")
    return e, d


def edge_distribution(edges, direction, centroid, normal, pixel, axis, *, reach):
    """:class:`EdgeDistribution` of the edge pixels within ``reach`` of a region's mass centre.

    Parameters
    ----------
    edges : (H, W) bool
        Edge pixels (:attr:`vision.edges.EdgeMap.edges`).
    direction : (H, W) float
        Their gradient directions, radians in the image.
    centroid : (2,) float
        The region's mass centre ``(u, v)``, pixels.
    normal : (3,) float
        The region's mean normal, camera frame.
    pixel : float
        Metres per pixel at the region.
    axis : float
        The region's axis in the image, radians.
    reach : float
        Metres in the face plane.
    """
    e, d = _check_map(edges, direction)
    A, E = _frame(normal, pixel, axis)
    v, u = np.nonzero(e)
    p = (np.stack([u - centroid[0], v - centroid[1]], axis=1) @ A.T) @ E.T
    keep = np.linalg.norm(p, axis=1) <= reach
    g = d[v[keep], u[keep]].astype(np.float64) + np.pi / 2  # the edge line, in the image
    t = np.stack([np.cos(g), np.sin(g)], axis=1) @ A.T @ E.T
    return EdgeDistribution(p[keep], np.arctan2(t[:, 1], t[:, 0]) % np.pi)


def _same_line(a, b, tolerance_rad):
    return np.abs((a - b + np.pi / 2) % np.pi - np.pi / 2) <= tolerance_rad


def _matched(points, tangents, other, *, tolerance, angle_deg, neighbours=16):
    """``(N,) bool``: for each of ``points`` ((N, 2)) with ``tangents``, whether ``other`` (an
    :class:`EdgeDistribution`) has a point within ``tolerance`` whose direction is within
    ``angle_deg`` (the ``neighbours`` nearest first, all of them where those are all near)."""
    from scipy.spatial import cKDTree

    if not len(other) or not len(points):
        return np.zeros(len(points), dtype=bool)
    tol = np.radians(angle_deg)
    tangents = np.asarray(tangents)
    tree = cKDTree(other.points)
    k = min(neighbours, len(other))
    bound = tolerance * (1 + 1e-9)  # the bound is strict; the tolerance is not
    dist, idx = tree.query(points, k=k, distance_upper_bound=bound)
    dist, idx = dist.reshape(len(points), k), idx.reshape(len(points), k)
    near = np.isfinite(dist)
    out = (near & _same_line(other.tangents[np.minimum(idx, len(other) - 1)], tangents[:, None], tol)).any(axis=1)
    full = np.flatnonzero(~out & near[:, -1])  # all k neighbours within reach: there may be more
    for i, found in zip(full, tree.query_ball_point(points[full], bound)):
        out[i] = bool(np.any(_same_line(other.tangents[found], tangents[i], tol)))
    return out


def half_turn_edges(dist, *, tolerance, angle_deg=ANGLE_TOLERANCE_DEG):
    """The :class:`EdgeDistribution` of the points of ``dist`` that a half turn does not map onto
    an edge of its own: no point of ``dist`` within ``tolerance`` metres of the reflected point
    (``-p``) has its direction within ``angle_deg``."""
    if not len(dist):
        return dist
    keep = ~_matched(-dist.points, dist.tangents, dist, tolerance=tolerance, angle_deg=angle_deg)
    return EdgeDistribution(dist.points[keep], dist.tangents[keep])


def predict(dist, centroid, normal, pixel, axis):
    """``(uv (N, 2) float64 pixels, lines (N,) float64 radians)``: where the edges of ``dist``
    fall in the image for a region at ``centroid`` with ``normal``, ``pixel`` and ``axis``,
    and the image direction of each edge line."""
    A, E = _frame(normal, pixel, axis)
    Ainv = np.linalg.inv(A)
    uv = np.asarray(centroid, dtype=np.float64) + (dist.points @ E) @ Ainv.T
    t = np.stack([np.cos(dist.tangents), np.sin(dist.tangents)], axis=1) @ E @ Ainv.T
    return uv, np.arctan2(t[:, 1], t[:, 0])


def edge_support(edges, direction, dist, centroid, normal, pixel, axis, *, radius=SEARCH_RADIUS_PX,
                 angle_deg=ANGLE_TOLERANCE_DEG):
    """``float`` in [0, 1]: the fraction of the edges of ``dist`` (see :func:`predict`) with an
    edge pixel of ``edges`` within ``radius`` pixels of the predicted place whose edge line is
    within ``angle_deg`` of the predicted direction; NaN when ``dist`` is empty."""
    if not len(dist):
        _check_map(edges, direction)
        return float("nan")
    return float(edges_found(edges, direction, dist, centroid, normal, pixel, axis, radius=radius,
                             angle_deg=angle_deg)[2].mean())


def edges_found(edges, direction, dist, centroid, normal, pixel, axis, *, radius=SEARCH_RADIUS_PX,
                angle_deg=ANGLE_TOLERANCE_DEG):
    """``(uv (N, 2), lines (N,), found (N,) bool)``: the search of :func:`edge_support`, per
    predicted edge of ``dist``: its place and direction in the image (:func:`predict`) and
    whether the edge map has it."""
    e, d = _check_map(edges, direction)
    uv, lines = predict(dist, centroid, normal, pixel, axis)
    H, W = e.shape
    r = int(radius)
    du, dv = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1))
    disk = du**2 + dv**2 <= radius**2 + 1e-9
    du, dv = du[disk], dv[disk]
    u = np.rint(uv[:, 0]).astype(np.int64)[:, None] + du
    v = np.rint(uv[:, 1]).astype(np.int64)[:, None] + dv
    inside = (u >= 0) & (u < W) & (v >= 0) & (v < H)
    uc, vc = np.clip(u, 0, W - 1), np.clip(v, 0, H - 1)
    found = inside & e[vc, uc] & _same_line(d[vc, uc] + np.pi / 2, lines[:, None], np.radians(angle_deg))
    return uv, lines, found.any(axis=1)


def common_edges(dists, *, tolerance, angle_deg=ANGLE_TOLERANCE_DEG, votes=2):
    """The :class:`EdgeDistribution` of the points of ``dists[0]`` that have an edge of the same
    direction within ``tolerance`` metres in at least ``votes - 1`` of the other distributions
    (the same region seen under other rotations about the view)."""
    first = dists[0]
    if not len(first):
        return first
    count = np.ones(len(first), dtype=int)
    for other in dists[1:]:
        count += _matched(first.points, first.tangents, other, tolerance=tolerance, angle_deg=angle_deg)
    keep = count >= votes
    return EdgeDistribution(first.points[keep], first.tangents[keep])


def thin(dist, limit):
    """At most ``limit`` points of ``dist``, evenly spaced in its order (edge pixels are dense
    along their lines: a subset searches the same lines)."""
    if len(dist) <= limit:
        return dist
    k = np.linspace(0, len(dist) - 1, limit).round().astype(int)
    return EdgeDistribution(dist.points[k], dist.tangents[k])


@dataclass(frozen=True, eq=False)
class EdgeModels:
    """The half-turn edges of one work-model region, one distribution per viewer direction.

    Attributes
    ----------
    directions : (J, 3) float64
        Unit viewer directions, object frame (from the part to the viewer).
    dists : tuple of EdgeDistribution
        The region's half-turn edges seen from each direction, relative to its mass centre and
        its axis (the work model's axis, wherever the view puts it).
    """

    directions: np.ndarray
    dists: tuple

    def nearest(self, direction):
        """The :class:`EdgeDistribution` of the direction nearest ``direction`` ((3,), object frame)."""
        if not len(self.dists):
            return EdgeDistribution(np.zeros((0, 2)), np.zeros(0))
        return self.dists[int(np.argmax(self.directions @ np.asarray(direction, dtype=np.float64)))]

    def to_arrays(self):
        """``(directions (3 J,), counts (J,), points (3 N,))`` float64, flat (work model entries)."""
        return (self.directions.ravel(), np.array([len(d) for d in self.dists], dtype=np.float64),
                np.concatenate([d.to_array() for d in self.dists]) if self.dists else np.zeros(0))

    @classmethod
    def from_arrays(cls, directions, counts, points):
        """The inverse of :meth:`to_arrays`."""
        dirs = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        counts = np.asarray(counts, dtype=np.float64).astype(int)
        flat = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(dirs) != len(counts) or (counts < 0).any() or counts.sum() != len(flat):
            raise InputError(f"edge models: {len(dirs)} directions, {len(counts)} counts and {len(flat)} points; "
                             "expected one count per direction, summing to the points")
        ends = np.cumsum(counts)
        return cls(dirs, tuple(EdgeDistribution.from_array(flat[e - c:e]) for c, e in zip(counts, ends)))


@dataclass(frozen=True)
class EdgeChoice:
    """What :func:`choose_by_edges` decided.

    Attributes
    ----------
    index : int
        The candidate chosen; 0 (the rules before A6) when undecided.
    supports : tuple of float
        Each candidate's :func:`edge_support`; NaN where it had too few half-turn edges to
        search for.
    decided : bool
        The best support beats every other by at least ``decisive``.
    """

    index: int
    supports: tuple
    decided: bool


def choose_by_edges(edges, direction, candidates, centroid, normal, pixel, *, decisive=DECISIVE,
                    min_edges=MIN_EDGES):
    """:class:`EdgeChoice`: which of a region's candidate interpretations its edges support best
    (rule A6; with candidates for two regions of the work model that look alike, the paper's
    L5 too).

    Parameters
    ----------
    edges, direction : (H, W)
        The edge map and its gradient directions.
    candidates : sequence of (EdgeModels, (3, 3) R_cam_obj, float axis)
        Each interpretation: the work-model region's :class:`EdgeModels`, the attitude it gives,
        and where it puts that region's axis in the image (radians). Typically both ends of the
        axis (``axis`` and ``axis + pi``) for each region that matches. Each is searched for
        with its distribution nearest its own viewer direction.
    centroid, normal, pixel
        The observed region's mass centre (pixels), mean normal (camera frame) and metres per pixel.
    decisive : float
        Support by which the best must beat every other candidate (those within
        ``DISTINCT_DEG`` of its attitude are the same attitude found twice, not rivals).
        Undecided while a rival has no support to compare (NaN).
    min_edges : int
        A candidate with fewer half-turn edges is not searched for (NaN support).
    """
    supports = []
    for models, R, axis in candidates:
        dist = models.nearest(np.asarray(R).T @ np.array([0.0, 0.0, -1.0]))
        supports.append(edge_support(edges, direction, dist, centroid, normal, pixel, axis)
                        if len(dist) >= min_edges else float("nan"))
    return decide(supports, [R for _, R, _ in candidates], decisive=decisive)


def distinct(R_a, R_b):
    """``bool``: two candidate attitudes (R_cam_obj, (3, 3)) are more than ``DISTINCT_DEG``
    apart, so that they are rivals rather than one attitude found twice."""
    return bool((np.trace(np.asarray(R_a) @ np.asarray(R_b).T) - 1) / 2 < np.cos(np.radians(DISTINCT_DEG)))


def decide(supports, rotations, *, decisive=DECISIVE):
    """:class:`EdgeChoice` from the candidates' ``supports`` (NaN: not searched for) and their
    attitudes ``rotations`` (R_cam_obj each): :func:`choose_by_edges`'s decision, for supports
    already measured (a subset of the candidates is decided on the same supports)."""
    s = np.array(supports, dtype=np.float64)
    finite = np.flatnonzero(np.isfinite(s))
    if len(finite) < 2:
        return EdgeChoice(0, tuple(s.tolist()), False)
    best = int(finite[np.argmax(s[finite])])
    rivals = [k for k in range(len(s)) if distinct(rotations[k], rotations[best])]
    decided = (bool(rivals) and bool(np.isfinite(s[rivals]).all())
               and bool(s[best] - max(s[k] for k in rivals) >= decisive))
    return EdgeChoice(best if decided else 0, tuple(s.tolist()), decided)
