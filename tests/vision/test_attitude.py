"""Attitude from a classified region: the two-vector fit, the face-shape rotation, the axis's end."""

import math

import numpy as np
import pytest

from scenes.errors import InputError
from scenes.transforms import axis_angle_matrix
from vision.attitude import (attitude_from_region, attitudes_from_region, lift_axis, rotation_angle_deg,
                             shape_rotation)
from vision.features import axis_skew, image_angle, plane_angle


def test_the_two_vector_fit_recovers_a_known_attitude():
    R_true = axis_angle_matrix(np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]), 2.1)
    n_obj, a_obj = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    n_cam = R_true @ n_obj
    if n_cam[2] > 0:  # face the camera: look at the other side
        R_true = np.diag([1.0, -1.0, -1.0]) @ R_true
        n_cam = R_true @ n_obj
    a_cam = R_true @ a_obj
    axis = math.atan2(a_cam[1], a_cam[0])  # the axis as the image shows it
    assert np.allclose(lift_axis(axis, n_cam), a_cam, atol=1e-9)
    R = attitude_from_region(n_cam, axis, n_obj, a_obj)
    assert rotation_angle_deg(R, R_true) < 1e-6


def test_the_attitudes_for_many_image_axes_at_once_turn_the_model_onto_each():
    n_cam = np.array([0.2, -0.3, -0.9]) / np.linalg.norm([0.2, -0.3, -0.9])
    n_obj, a_obj = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    axes = np.radians(np.arange(0.0, 360.0, 15.0))
    Rs = attitudes_from_region(n_cam, axes, n_obj, a_obj)
    assert Rs.shape == (24, 3, 3)
    for axis, R in zip(axes, Rs):
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
        assert np.allclose(R @ n_obj, n_cam, atol=1e-12)  # the model's normal onto the observed one
        assert np.allclose(R @ a_obj, lift_axis(axis, n_cam), atol=1e-12)  # its axis onto the image's
    with pytest.raises(InputError, match="edge-on"):
        attitudes_from_region([1.0, 0.0, 0.0], axes, n_obj, a_obj)
    with pytest.raises(InputError, match="axis lies along the normal"):
        attitudes_from_region(n_cam, axes, n_obj, n_obj)


def test_the_face_shape_rotation_is_the_circular_shift_between_the_curves():
    rng = np.random.default_rng(2)
    model = 0.02 + 0.005 * rng.random(72)
    step = 2 * math.pi / 72
    for k in (0, 5, 40, 71):
        got = shape_rotation(np.roll(model, k), model)
        assert abs(np.angle(np.exp(1j * (got - k * step)))) < 0.3 * step  # within the parabola's sub-bin shift
    with pytest.raises(InputError, match="bins"):
        shape_rotation(model[:10], model)


def test_angles_in_the_face_plane_and_the_image_are_inverse():
    n = np.array([0.5, -0.3, -0.8]) / np.linalg.norm([0.5, -0.3, -0.8])
    for a in (-2.5, 0.1, 1.4):
        assert image_angle(plane_angle(a, n, 0.7), n, 0.7) == pytest.approx(a)
    # head-on, the face plane is the image
    assert plane_angle(0.9, [0, 0, -1.0]) == pytest.approx(0.9)


def test_the_skew_says_which_end_the_area_leans_to():
    v, u = np.mgrid[0:120, 0:120]
    wide_left = (u >= 20) & (u <= 100) & (np.abs(v - 60) <= (100 - u) * 0.25)  # apex at the right
    assert axis_skew(wide_left, [0, 0, -1.0], 0.0) > 0.1  # a long tail towards +u
    assert axis_skew(wide_left, [0, 0, -1.0], math.pi) < -0.1
    square = (np.abs(u - 60) <= 20) & (np.abs(v - 60) <= 20)
    assert abs(axis_skew(square, [0, 0, -1.0], 0.3)) < 1e-9
