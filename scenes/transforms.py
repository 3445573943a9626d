"""Rigid transforms as 4x4 arrays.

Naming: ``T_a_b`` maps points expressed in frame ``b`` into frame ``a``, so
``T_a_c = T_a_b @ T_b_c``. Quaternions follow pybullet's ``(x, y, z, w)`` order.
"""

import numpy as np


def make_transform(R, t):
    """Compose a rigid transform.

    Parameters
    ----------
    R : (3, 3) array_like, rotation matrix.
    t : (3,) array_like, translation in metres.

    Returns
    -------
    T : (4, 4) float64
    """
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, dtype=np.float64)
    T[:3, 3] = np.asarray(t, dtype=np.float64)
    return T


def invert_transform(T):
    """Inverse of a rigid transform, ``(4, 4) float64``, without a general matrix inverse."""
    T = np.asarray(T, dtype=np.float64)
    R = T[:3, :3]
    return make_transform(R.T, -R.T @ T[:3, 3])


def quat_to_matrix(q_xyzw):
    """Rotation matrix ``(3, 3) float64`` of a quaternion ``(x, y, z, w)`` (normalised here)."""
    return quats_to_matrices(np.asarray(q_xyzw, dtype=np.float64)[None])[0]


def quats_to_matrices(q_xyzw):
    """Rotation matrices ``(N, 3, 3) float64`` of quaternions ``(N, 4)`` in ``(x, y, z, w)`` order."""
    q = np.asarray(q_xyzw, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=1)


def matrix_to_quat(R):
    """Quaternion ``(x, y, z, w)`` with ``w >= 0`` of a rotation matrix ``(3, 3)``."""
    R = np.asarray(R, dtype=np.float64)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i] = s / 4
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def axis_angle_matrix(axis, angle):
    """Rotation matrix ``(3, 3)`` by ``angle`` radians about the unit vector ``axis``."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


def random_rotation(rng):
    """A rotation matrix ``(3, 3)`` drawn uniformly from SO(3) with ``rng`` (a numpy Generator)."""
    q = rng.standard_normal(4)
    return quat_to_matrix(q / np.linalg.norm(q))


def rotation_angle(R):
    """Angle in radians of the rotation ``(3, 3)``, in ``[0, pi]``."""
    c = (np.trace(np.asarray(R, dtype=np.float64)) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))
