"""The attitude of a classified region: the viewer direction and the rotation about it.

Within a representative attitude's range, the viewer direction follows from the mass centre of
the region's EGI (rule A1: its mean normal, which belongs to a known direction of the part) and
the rotation about it from the region's original face shape (A4): the circular shift that
best turns the work model's ``d(theta)`` onto the observed one (:func:`shape_rotation`) moves
the model's axis into the observation. Both are matched to the same
two directions of the work model, in the object frame, by the two-vector (TRIAD) fit.
:func:`candidate_axes` gives the next-best shifts too, and the edge rule
(:func:`vision.edge_distribution.choose_by_edges`) picks among them and the two ends of each.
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
    return attitudes_from_region(mean_normal, [axis], model_normal, model_axis)[0]


def attitudes_from_region(mean_normal, axes, model_normal, model_axis):
    """``(A, 3, 3) float64``: :func:`attitude_from_region` for each of the image ``axes``
    ((A,) radians) at once."""
    n = np.asarray(mean_normal, dtype=np.float64)
    if abs(n[2]) < 1e-6:
        raise InputError(f"normal: {n.tolist()!r}; expected a face not seen edge-on")
    axes = np.asarray(axes, dtype=np.float64).reshape(-1)
    a = np.stack([np.cos(axes), np.sin(axes), -(n[0] * np.cos(axes) + n[1] * np.sin(axes)) / n[2]], axis=1)
    lifted = a / np.linalg.norm(a, axis=1, keepdims=True)  # lift_axis of each
    p = n / np.linalg.norm(n)
    s = lifted - (lifted @ p)[:, None] * p
    ns = np.linalg.norm(s, axis=1)
    if (ns < 1e-9).any():
        raise InputError("directions: the axis lies along the normal; expected two independent directions")
    s = s / ns[:, None]
    observed = np.stack([np.broadcast_to(p, s.shape), s, np.cross(p, s)], axis=2)  # _frame of each
    return observed @ _frame(model_normal, model_axis).T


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


SKEW_MIN = 0.1  # a work model's skewness below this says nothing about the axis's ends


def shape_rotations(shape, model_shape, *, count=1, separation_deg=20.0):
    """``list`` of up to ``count`` radians in [0, 2 pi): the circular shifts at the lowest local
    minima of the cost of :func:`shape_rotation`, best first (the first is its answer), each at
    least ``separation_deg`` from the better ones."""
    d, m = np.asarray(shape, dtype=np.float64), np.asarray(model_shape, dtype=np.float64)
    if d.shape != m.shape or d.ndim != 1 or len(d) < 3:
        raise InputError(f"shape: {d.shape} bins; expected the work model's {m.shape}, at least 3")
    n = len(d)
    rolled = m[(np.arange(n)[None, :] - np.arange(n)[:, None]) % n]  # row k: np.roll(m, k)
    cost = np.sum((rolled - d) ** 2, axis=1)
    minima = ([k for k in range(n) if cost[k] <= cost[(k - 1) % n] and cost[k] < cost[(k + 1) % n]]
              or [int(np.argmin(cost))])
    out = []
    for k in sorted(minima, key=lambda k: (cost[k], k)):
        a, b, c = cost[(k - 1) % n], cost[k], cost[(k + 1) % n]
        den = a - 2 * b + c
        frac = 0.5 * (a - c) / den if den > 0 else 0.0
        phi = float(((k + np.clip(frac, -0.5, 0.5)) * 2 * np.pi / n) % (2 * np.pi))
        if all(abs((phi - x + np.pi) % (2 * np.pi) - np.pi) >= np.radians(separation_deg) for x in out):
            out.append(phi)
        if len(out) == count:
            break
    return out


def shape_rotation(shape, model_shape):
    """Radians ``phi`` in [0, 2 pi) that turn the work model's face shape onto the observed one,
    ``shape(theta) ~ model_shape(theta - phi)`` (both ``d(theta)`` from their own image-x
    reference, :func:`vision.features.face_shape`): the best circular shift, refined by a
    parabola through its neighbours (rule A4 on the whole outline, not only its axis)."""
    return shape_rotations(shape, model_shape, count=1)[0]


def candidate_axes(observed, model, alpha, *, count=1):
    """``list`` of radians in the image: where the work model region ``model``'s axis (at
    ``alpha`` from its image x, in its face plane) may lie in the ``observed`` region, best
    first (both regions have ``coverage``, ``shape``, ``skew``, ``mean_normal``, ``axis`` and
    ``mask``, as :class:`vision.interpretation.RegionView`).

    A4: the circular shifts that turn the model's ``d(theta)`` onto the observed one
    (:func:`shape_rotations`, ``count`` of them), when both curves hold a boundary point in at
    least 90% of their bins; otherwise (a face not star-shaped about its mass centre, whose
    filled-in bins differ between views) the observed canonical axis alone. A3: of each, the
    end of the axis where the area leans the same way as the model's, when both skews are clear
    of ``SKEW_MIN`` (a symmetric outline leaves the end open).
    """
    from vision.features import axis_skew, image_angle

    if observed.coverage >= 0.9 and model.coverage >= 0.9:
        axes = [image_angle(alpha + phi, observed.mean_normal)
                for phi in shape_rotations(observed.shape, model.shape, count=count)]
    else:
        axes = [observed.axis]
    out = []
    for axis in axes:
        if abs(model.skew) > SKEW_MIN:
            skew = axis_skew(observed.mask, observed.mean_normal, axis)
            if abs(skew) > SKEW_MIN and np.sign(skew) != np.sign(model.skew):
                axis += np.pi
        out.append(float(axis))
    return out


def determine_axis(observed, model, alpha):
    """Radians in the image: the best of :func:`candidate_axes` (rules A4 and A3)."""
    return candidate_axes(observed, model, alpha, count=1)[0]


def rotation_angle_deg(R_a, R_b):
    """Degrees of the rotation between two rotation matrices."""
    c = (np.trace(np.asarray(R_a) @ np.asarray(R_b).T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
