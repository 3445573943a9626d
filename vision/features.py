"""Features of a region, one implementation each, shared by the recognizer and the tree compiler.

The compiler (``tree/``) computes them on synthetic maps of the part alone, the recognizer on
the maps of a scene; both call these functions.

Pixel coordinates are OpenCV's (u to the right, v down).
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError
from vision.attitude import roll


@dataclass(frozen=True)
class Moments:
    """Area, mass centre and second moments of a set of pixels.

    Attributes
    ----------
    area : int
        Pixels.
    centroid : (2,) float64
        ``(u, v)``, pixels.
    second : (3,) float64
        Central second moments ``(mu_uu, mu_uv, mu_vv)`` per pixel of area, pixels^2.
    major_axis : float
        Radians in (-pi/2, pi/2], ``atan2(dv, du)`` of the direction in which the pixels spread
        most: the eigenvector of the largest second moment (the axis of *least* moment of
        inertia of the region as a lamina). This is the paper's "maximum inertia direction":
        the direction of the largest second moment of the pixel distribution, which the
        representative attitude puts on the image x axis.
    elongation : float
        Smaller over larger eigenvalue of the second moments (1: no unique direction).
    """

    area: int
    centroid: np.ndarray
    second: np.ndarray
    major_axis: float
    elongation: float


def _axis_angle(direction):
    """Radians in (-pi/2, pi/2] of an undirected 2-D axis ``direction``."""
    angle = float(np.arctan2(direction[1], direction[0]))
    if angle <= -np.pi / 2:
        angle += np.pi
    elif angle > np.pi / 2:
        angle -= np.pi
    return angle


def mask_moments(mask):
    """:class:`Moments` of the True pixels of ``mask`` ((H, W) bool, at least one True)."""
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.dtype != bool:
        raise InputError(f"mask: {mask.dtype} array of shape {mask.shape}; expected (H, W) bool")
    v, u = np.nonzero(mask)
    if len(u) == 0:
        raise InputError("mask: no pixel set; expected a region of at least one pixel")
    return point_moments(np.stack([u, v], axis=1).astype(np.float64))


def point_moments(points, weights=None):
    """:class:`Moments` of 2-D points ((N, 2) float, optional (N,) weights: then ``area`` is
    their sum, rounded)."""
    p = np.asarray(points, dtype=np.float64)
    w = np.ones(len(p)) if weights is None else np.asarray(weights, dtype=np.float64)
    total = w.sum()
    c = (w[:, None] * p).sum(axis=0) / total
    d = p - c
    m = np.array([np.sum(w * d[:, 0] ** 2), np.sum(w * d[:, 0] * d[:, 1]), np.sum(w * d[:, 1] ** 2)]) / total
    evals, evecs = np.linalg.eigh(np.array([[m[0], m[1]], [m[1], m[2]]]))
    angle = _axis_angle(evecs[:, 1])
    return Moments(int(round(total)), c, m, angle, float(evals[0] / evals[1]) if evals[1] > 0 else 1.0)


def deskew(normal):
    """``(2, 2) float64``: the map from image offsets to offsets in the plane of a face with unit
    ``normal`` (camera frame, facing the camera), under orthographic projection.

    The image foreshortens a face along its tilt direction ``t`` (the normal's image-plane
    part) by ``cos(tilt) = |n_z|``; this is the inverse, ``I + (1 / |n_z| - 1) t t^T``: the
    paper's affine matrix from the surface orientation, inverted. Offsets keep the image's
    axes, stretched along ``t``.
    """
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    norm = np.linalg.norm(n)
    if not np.isfinite(norm) or norm < 1e-9:
        raise InputError(f"normal: {n.tolist()!r}; expected a unit vector")
    n = n / norm
    cz = abs(n[2])
    if cz < 0.05:
        raise InputError(f"normal: {n.tolist()!r}; expected a face turned less than 87 deg from the camera")
    t = n[:2]
    tn = np.linalg.norm(t)
    if tn < 1e-12:
        return np.eye(2)
    t = t / tn
    return np.eye(2) + (1.0 / cz - 1.0) * np.outer(t, t)


@dataclass(frozen=True)
class FaceInertia:
    """The original face inertia: the region's area and second moments in the plane of the face.

    Attributes
    ----------
    area : float
        Square metres of face.
    moments : (2,) float64
        Principal second moments per unit area, ascending, m^2.
    major_axis : float
        Radians, image frame (``atan2(dv, du)``), of the direction of the larger moment, mapped
        back into the image.
    elongation : float
        ``moments[0] / moments[1]``.
    """

    area: float
    moments: np.ndarray
    major_axis: float
    elongation: float


def face_inertia(mask, normal, pixel):
    """:class:`FaceInertia` of a region (``mask`` (H, W) bool) of a planar face of unit
    ``normal`` (camera frame) seen with ``pixel`` metres per pixel (orthographic)."""
    m = mask_moments(mask)
    A = deskew(normal) * float(pixel)
    M = np.array([[m.second[0], m.second[1]], [m.second[1], m.second[2]]])
    Mf = A @ M @ A.T
    evals, evecs = np.linalg.eigh(Mf)
    angle = _axis_angle(np.linalg.solve(A, evecs[:, 1]))  # back into image offsets
    area = m.area * float(pixel) ** 2 * abs(np.linalg.det(deskew(normal)))
    return FaceInertia(float(area), evals, angle, float(evals[0] / evals[1]) if evals[1] > 0 else 1.0)


def face_shape(mask, normal, pixel, *, bins=36, reference=None):
    """The original face shape ``d(theta)``: ``(bins,) float64`` metres from the mass centre
    to the boundary, the farthest boundary point in each angular bin of the face plane (bin k
    holds theta in [k, k + 1) * 2 pi / bins), theta measured in the face plane from the major
    axis (:func:`face_inertia`), or from the image direction ``reference`` (radians) when
    given; bins without a boundary point take their neighbours' mean. The axis has two ends:
    compare with the curve shifted by half its length too."""
    mask = np.asarray(mask)
    fi = face_inertia(mask, normal, pixel)
    d, _ = _face_shape(mask, normal, pixel, bins, fi, reference)
    return d


def shape_coverage(mask, normal, pixel, *, bins=36, reference=None):
    """Fraction of :func:`face_shape`'s angular bins that hold a boundary point (the rest are
    filled from their neighbours): below 1 where the face is not star-shaped about its mass
    centre (an L-shaped face), and ``d(theta)`` then depends on the view."""
    _, coverage = _face_shape(mask, normal, pixel, bins, face_inertia(mask, normal, pixel), reference)
    return coverage


def _face_shape(mask, normal, pixel, bins, fi, reference):
    import cv2

    m = mask_moments(mask)
    inner = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    v, u = np.nonzero(mask & ~inner.astype(bool))
    A = deskew(normal) * float(pixel)
    p = (np.stack([u - m.centroid[0], v - m.centroid[1]], axis=1)) @ A.T
    start = fi.major_axis if reference is None else float(reference)
    axis = A @ np.array([np.cos(start), np.sin(start)])
    axis /= np.linalg.norm(axis)
    ortho = np.array([-axis[1], axis[0]])
    theta = np.arctan2(p @ ortho, p @ axis) % (2 * np.pi)
    r = np.linalg.norm(p, axis=1)
    k = np.minimum((theta / (2 * np.pi) * bins).astype(int), bins - 1)
    d = np.full(bins, np.nan)
    np.fmax.at(d, k, r)
    coverage = float(np.isfinite(d).mean())
    if np.isnan(d).all():
        return np.zeros(bins), 0.0
    for _ in range(bins):
        gap = np.isnan(d)
        if not gap.any():
            break
        near = np.stack([np.roll(d, 1), np.roll(d, -1)])
        count = np.isfinite(near).sum(axis=0)
        fill = np.where(count > 0, np.nansum(near, axis=0) / np.maximum(count, 1), np.nan)
        d[gap] = fill[gap]
    return d, coverage


def plane_angle(image_angle, normal, reference=0.0):
    """Radians in the face plane (of unit ``normal``, camera frame) from the image direction
    ``reference`` to the image direction ``image_angle``, both taken into the plane through the
    affine matrix (:func:`deskew`); the inverse of :func:`image_angle`."""
    A = deskew(normal)
    r = A @ np.array([np.cos(reference), np.sin(reference)])
    r /= np.linalg.norm(r)
    x = A @ np.array([np.cos(image_angle), np.sin(image_angle)])
    return float(np.arctan2(r[0] * x[1] - r[1] * x[0], r @ x))


def image_angle(plane_angle_, normal, reference=0.0):
    """Radians in the image of the face-plane direction ``plane_angle_`` from ``reference``
    (see :func:`plane_angle`)."""
    A = deskew(normal)
    r = A @ np.array([np.cos(reference), np.sin(reference)])
    r /= np.linalg.norm(r)
    o = np.array([-r[1], r[0]])
    d = np.linalg.solve(A, np.cos(plane_angle_) * r + np.sin(plane_angle_) * o)
    return float(np.arctan2(d[1], d[0]))


def axis_skew(mask, normal, angle):
    """The region's skewness along the image direction ``angle`` (radians), measured in the face
    plane: third over second moment^1.5 of its pixels' offsets from the mass centre (0 for a
    region symmetric about its centre; its sign says which end of an axis the area leans to)."""
    mask = np.asarray(mask)
    m = mask_moments(mask)
    v, u = np.nonzero(mask)
    A = deskew(normal)
    p = np.stack([u - m.centroid[0], v - m.centroid[1]], axis=1) @ A.T
    a = A @ np.array([np.cos(angle), np.sin(angle)])
    x = p @ (a / np.linalg.norm(a))
    m2 = np.mean(x**2)
    return float(np.mean(x**3) / m2**1.5) if m2 > 0 else 0.0


def egi(normals, weights, directions):
    """The extended Gaussian image: ``(D,) float64`` total weight of the normals nearest each
    of the unit ``directions`` ((D, 3), e.g. a dome's centres).

    Parameters
    ----------
    normals : (N, 3) float
        Unit normals (any frame; ``directions`` in the same).
    weights : (N,) float
        Surface area of each, square metres (a needle map pixel: ``pixel^2 / |n_z|``).
    """
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    D = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if len(w) != len(n):
        raise InputError(f"weights: {len(w)} values for {len(n)} normals; expected one each")
    return np.bincount(np.argmax(n @ D.T, axis=1), weights=w, minlength=len(D)) if len(n) else np.zeros(len(D))


def needle_areas(normals, pixel):
    """``(N,) float64``: the surface area each needle map pixel sees, ``pixel^2 / |n_z|``
    (orthographic), for unit camera-frame ``normals`` ((N, 3))."""
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    return float(pixel) ** 2 / np.maximum(np.abs(n[:, 2]), 0.05)


SURFACE_CLASSES = ("planar", "cylindrical", "elliptic", "hyperbolic")


def surface_classes(normals, mask, pixel, *, sigma=2.0, planar_curvature=15.0):
    """``(H, W) int8``: the surface characteristic class of each pixel of the region (0 planar,
    1 cylindrical, 2 elliptic, 3 hyperbolic: :data:`SURFACE_CLASSES`; -1 outside it, and on its
    border where the derivatives lack neighbours), from the Gaussian and mean curvature of the
    needle map.

    The surface z(x, y) has gradient ``p = -n_x / n_z``, ``q = -n_y / n_z``; their derivatives
    (over normals smoothed by ``sigma`` pixels) give the second fundamental form, so
    ``K = (z_xx z_yy - z_xy^2) / (1 + p^2 + q^2)^2`` and
    ``H = ((1 + q^2) z_xx - 2 p q z_xy + (1 + p^2) z_yy) / (2 (1 + p^2 + q^2)^1.5)``. A principal
    curvature below ``planar_curvature`` (1/m: radius above 67 mm by default) counts as flat:
    both flat is planar, one is cylindrical, else elliptic (K > 0) or hyperbolic (K < 0).
    """
    n = np.asarray(normals, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    if n.shape != mask.shape + (3,):
        raise InputError(f"normals {n.shape} and mask {mask.shape}: expected (H, W, 3) and (H, W)")
    if not mask.any():
        return np.full(mask.shape, -1, dtype=np.int8)
    # the work is done on the region's box, widened by the blur's reach and the derivatives' pixel,
    # which gives the same classes as the whole image
    box = bounding_box(mask, int(np.ceil(4 * sigma)) + 2)
    out = np.full(mask.shape, -1, dtype=np.int8)
    out[box] = _surface_classes(n[box], mask[box], pixel, sigma, planar_curvature)
    return out


def _surface_classes(n, mask, pixel, sigma, planar_curvature):
    import cv2

    wts = cv2.GaussianBlur(mask.astype(np.float64), (0, 0), sigma)
    sm = np.stack([cv2.GaussianBlur(np.where(mask, n[..., k], 0.0), (0, 0), sigma) for k in range(3)], axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        sm = sm / wts[..., None]
        nz = np.where(np.abs(sm[..., 2]) > 0.05, sm[..., 2], -0.05)
        p, q = -sm[..., 0] / nz, -sm[..., 1] / nz
    zxx, zxy = np.gradient(p, axis=1) / pixel, np.gradient(p, axis=0) / pixel
    zyy = np.gradient(q, axis=0) / pixel
    g = 1 + p**2 + q**2
    K = (zxx * zyy - zxy**2) / g**2
    H = ((1 + q**2) * zxx - 2 * p * q * zxy + (1 + p**2) * zyy) / (2 * g**1.5)
    root = np.sqrt(np.maximum(H**2 - K, 0.0))
    k1, k2 = np.abs(H + root), np.abs(H - root)
    inner = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)  # derivatives need neighbours
    use = inner if inner.any() else mask
    flat1, flat2 = k1 < planar_curvature, k2 < planar_curvature
    planar, cyl = flat1 & flat2, flat1 ^ flat2
    curved = np.where(K > 0, 2, np.where(K <= 0, 3, -1))  # a NaN curvature is in no class
    classes = np.where(planar, 0, np.where(cyl, 1, curved)).astype(np.int8)
    return np.where(use, classes, -1).astype(np.int8)


def bounding_box(mask, margin=0):
    """``(slice, slice)``: the rows and columns of the True pixels of ``mask`` ((H, W) bool, at
    least one True), widened by ``margin`` pixels and clipped to the image."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    h, w = mask.shape
    return (slice(max(int(rows[0]) - margin, 0), min(int(rows[-1]) + margin + 1, h)),
            slice(max(int(cols[0]) - margin, 0), min(int(cols[-1]) + margin + 1, w)))


def surface_characteristics(normals, mask, pixel, *, sigma=2.0, planar_curvature=15.0):
    """The surface characteristic distribution: ``(4,) float64`` fractions of the region's
    pixels that are planar, cylindrical, elliptic and hyperbolic (:data:`SURFACE_CLASSES`),
    from :func:`surface_classes`."""
    c = surface_classes(normals, mask, pixel, sigma=sigma, planar_curvature=planar_curvature)
    counts = np.bincount(c[c >= 0], minlength=4)[:4].astype(np.float64)
    return counts / max(counts.sum(), 1)


def canonical_axis(mask, normal, pixel):
    """Radians in the image: the image direction of the face's own major axis
    (:func:`face_inertia`, undone through the affine matrix), turned to the end the face is
    skewed towards (positive third moment along it, measured in the face plane), so that it
    names one direction of the part over a full turn. A face without a unique axis
    (elongation > 0.9) gives its (arbitrary) major axis unturned."""
    mask = np.asarray(mask)
    fi = face_inertia(mask, normal, pixel)
    if fi.elongation > 0.9:
        return float(fi.major_axis)
    angle = fi.major_axis
    if axis_skew(mask, normal, angle) < 0:
        angle += np.pi
    return float(angle)


def region_pixel(mask, depth, K):
    """Metres per pixel on a region (``mask`` (H, W) bool): its median z-depth over the focal
    length of ``K``, or ``1 / f`` where it has no depth."""
    z = np.asarray(depth, dtype=np.float64)[np.asarray(mask) & np.isfinite(depth)]
    return (float(np.median(z)) if z.size else 1.0) / float(np.asarray(K)[0, 0])


def mean_normal(normals, pixel=1.0):
    """``(3,) float64``: the mass centre of the EGI of needle-map ``normals`` ((N, 3), camera
    frame): their mean weighted by the surface each pixel sees, normalised."""
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if not len(n):
        raise InputError("normals: none; expected the normals of a region")
    m = (needle_areas(n, pixel)[:, None] * n).sum(axis=0)
    return m / np.linalg.norm(m)


RULE_FEATURES = ("L1", "L2", "L3", "L4", "L6")


def region_description(labels, regions, target, normals, depth, K, egi_directions, *, bins=36):
    """The features of one target region that the classification rules compare.

    Parameters
    ----------
    labels : (H, W) int
        Region labels (:func:`vision.regions.label_regions`).
    regions : sequence of vision.regions.Region
    target : int
        The target region's label.
    normals : (H, W, 3) float
        Needle map, camera frame.
    depth : (H, W) float
        z-depth, metres (NaN where unknown): sets the pixel size, ``z / f``.
    K : (3, 3) float
        The camera's intrinsics.
    egi_directions : (D, 3) float
        The EGI's cells (a dome's centres).

    Returns
    -------
    dict of str -> (k,) float64
        ``L1``: original face inertia, ``[sqrt(area) m, elongation]``; ``L2``: face shape
        ``d(theta)``, metres, from the canonical axis (:func:`canonical_axis`); ``L3``: EGI of
        the region's normals, turned so the canonical axis is the image x axis, unit mass; ``L4``: surface
        characteristic fractions; ``L6``: brother regions, ``[count, distance to the nearest,
        to the second nearest]`` (metres between mass centres, 0 when absent). Everything is
        independent of the rotation about the view, except for a face without a unique axis,
        whose L2 and L3 then turn with it.
    """
    mask = np.asarray(labels) == target
    if not mask.any():
        raise InputError(f"target: region {target} is not in the labels")
    n = np.asarray(normals, dtype=np.float64)
    pixel = region_pixel(mask, depth, K)
    mean = mean_normal(n[mask], pixel)
    fi = face_inertia(mask, mean, pixel)
    angle = canonical_axis(mask, mean, pixel)
    nr = n[mask] @ roll(angle).T  # camera -> axis frame
    h = egi(nr, needle_areas(n[mask], pixel), egi_directions)
    d = face_shape(mask, mean, pixel, bins=bins)
    if abs(np.angle(np.exp(1j * (angle - fi.major_axis)))) > np.pi / 2:  # exactly 0 or pi apart
        d = np.roll(d, -(bins // 2))  # theta from the canonical end of the axis
    by_label = {r.label: r for r in regions}
    me = by_label.get(target)
    others = sorted(float(np.linalg.norm(r.centroid - me.centroid)) * pixel for r in regions if r.label != target) \
        if me is not None else []
    brothers = [len(others)] + (others + [0.0, 0.0])[:2]
    return {"L1": np.array([np.sqrt(fi.area), fi.elongation]), "L2": d, "L3": h / max(h.sum(), 1e-300),
            "L4": surface_characteristics(n, mask, pixel), "L6": np.array(brothers, dtype=np.float64)}
