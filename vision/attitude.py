"""The attitude of a classified region: the viewer direction and the rotation about it.

Within a representative attitude's range, the viewer direction follows from the mass centre of
the region's EGI (rule A1: its mean normal, which belongs to a known direction of the part) and
the rotation about it from the region's original face shape (A4): the circular shift that
best turns the work model's ``d(theta)`` onto the observed one (:func:`shape_rotation`) moves
the model's axis into the observation. Both are matched to the same
two directions of the work model, in the object frame, by the two-vector (TRIAD) fit.
Edges (A6, A7), which would settle a region symmetric about its axis, are not used yet.
"""

import numpy as np

from scenes.errors import InputError


def roll(angle):
    """``(3, 3) float64``: the camera turned about its z axis by ``angle`` (radians), as a
    rotation of camera frames: its new x axis is the image direction ``angle``."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def lift_axis(axis, normal):
    """``(3,) float64``: the unit direction in the plane of unit ``normal`` (camera frame) whose
    image is the direction ``axis`` (radians, ``atan2(dv, du)``), under orthographic view."""
    n = np.asarray(normal, dtype=np.float64)
    a = np.array([np.cos(axis), np.sin(axis), 0.0])
    if abs(n[2]) < 1e-6:
        raise InputError(f"normal: {n.tolist()!r}; expected a face not seen edge-on")
    a[2] = -(n[0] * a[0] + n[1] * a[1]) / n[2]
    return a / np.linalg.norm(a)


def _frame(primary, secondary):
    p = np.asarray(primary, dtype=np.float64)
    p = p / np.linalg.norm(p)
    s = np.asarray(secondary, dtype=np.float64)
    s = s - (s @ p) * p
    ns = np.linalg.norm(s)
    if ns < 1e-9:
        raise InputError("directions: the axis lies along the normal; expected two independent directions")
    s = s / ns
    return np.stack([p, s, np.cross(p, s)], axis=1)


def attitude_from_region(mean_normal, axis, model_normal, model_axis):
    """``(3, 3) float64`` R_cam_obj that turns the work model's directions onto the observed ones.

    Parameters
    ----------
    mean_normal : (3,) float
        The region's EGI mass centre (mean normal), camera frame.
    axis : float
        The region's canonical axis in the image, radians.
    model_normal, model_axis : (3,) float
        The same two directions of the work model, object frame.
    """
    observed = _frame(mean_normal, lift_axis(axis, mean_normal))
    model = _frame(model_normal, model_axis)
    return observed @ model.T


def half_turn(shape, model_shape):
    """Radians to add to a region's canonical axis, 0 or pi: the end of the axis whose face
    shape ``d(theta)`` ((bins,), from :func:`vision.features.region_description`) matches the
    work model's better (the skew that picks the end is weak for a nearly symmetric face)."""
    d, m = np.asarray(shape, dtype=np.float64), np.asarray(model_shape, dtype=np.float64)
    if d.shape != m.shape:
        raise InputError(f"shape: {d.shape} bins; expected the work model's {m.shape}")
    same = np.linalg.norm(d - m)
    turned = np.linalg.norm(np.roll(d, len(d) // 2) - m)
    return float(np.pi) if turned < same else 0.0


def shape_rotation(shape, model_shape):
    """Radians ``phi`` in [0, 2 pi) that turn the work model's face shape onto the observed one,
    ``shape(theta) ~ model_shape(theta - phi)`` (both ``d(theta)`` from their own image-x
    reference, :func:`vision.features.face_shape`): the best circular shift, refined by a
    parabola through its neighbours (rule A4 on the whole outline, not only its axis)."""
    d, m = np.asarray(shape, dtype=np.float64), np.asarray(model_shape, dtype=np.float64)
    if d.shape != m.shape or d.ndim != 1 or len(d) < 3:
        raise InputError(f"shape: {d.shape} bins; expected the work model's {m.shape}, at least 3")
    n = len(d)
    cost = np.array([np.sum((np.roll(m, k) - d) ** 2) for k in range(n)])
    k = int(np.argmin(cost))
    a, b, c = cost[(k - 1) % n], cost[k], cost[(k + 1) % n]
    den = a - 2 * b + c
    frac = 0.5 * (a - c) / den if den > 0 else 0.0
    return float(((k + np.clip(frac, -0.5, 0.5)) * 2 * np.pi / n) % (2 * np.pi))


def rotation_angle_deg(R_a, R_b):
    """Degrees of the rotation between two rotation matrices."""
    c = (np.trace(np.asarray(R_a) @ np.asarray(R_b).T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
