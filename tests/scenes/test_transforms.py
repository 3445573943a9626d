"""Rigid transforms: inverses, quaternion round trips, known rotations."""

import numpy as np
import pytest

from scenes.transforms import (axis_angle_matrix, invert_transform, make_transform, matrix_to_quat,
                               quat_to_matrix, quats_to_matrices, random_rotation, rotation_angle)


def test_transform_composed_with_its_inverse_is_identity(rng):
    for _ in range(20):
        T = make_transform(random_rotation(rng), rng.normal(size=3))
        np.testing.assert_allclose(T @ invert_transform(T), np.eye(4), atol=1e-12)


def test_quaternion_round_trip(rng):
    R = np.stack([random_rotation(rng) for _ in range(50)])
    q = np.stack([matrix_to_quat(r) for r in R])
    assert np.all(q[:, 3] >= 0)
    np.testing.assert_allclose(quats_to_matrices(q), R, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(q[0]), R[0], atol=1e-12)


def test_known_rotation_about_z():
    R = axis_angle_matrix([0, 0, 1], np.pi / 2)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(quat_to_matrix([0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)]), R, atol=1e-15)
    assert rotation_angle(R) == pytest.approx(np.pi / 2)
