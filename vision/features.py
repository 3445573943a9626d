"""Features of a region, one implementation each, shared by the recognizer and the tree compiler.

The compiler (``tree/``) computes them on synthetic maps of the part alone, the recognizer on
the maps of a scene; both call these functions.

Pixel coordinates are OpenCV's (u to the right, v down).
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError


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
    major = evecs[:, 1]
    angle = float(np.arctan2(major[1], major[0]))
    if angle <= -np.pi / 2:
        angle += np.pi
    elif angle > np.pi / 2:
        angle -= np.pi
    return Moments(int(round(total)), c, m, angle, float(evals[0] / evals[1]) if evals[1] > 0 else 1.0)
