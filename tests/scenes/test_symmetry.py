"""Symmetry detection on shapes whose symmetry group is known."""

import numpy as np
import pytest
import trimesh

from scenes.faces import segment_faces
from scenes.library import load_part
from scenes.symmetry import detect_symmetry
from scenes.transforms import rotation_angle


def detect(mesh):
    mesh = mesh.copy()
    mesh.apply_translation(-mesh.center_mass)
    _, faces = segment_faces(mesh)
    _, axes = np.linalg.eigh(mesh.moment_inertia)
    return detect_symmetry(mesh, faces=faces, principal_axes=axes)


def test_box_with_three_different_sides_is_d2():
    s = detect(trimesh.creation.box((0.05, 0.03, 0.02)))
    assert s.label == "D2"
    assert len(s.discrete) == 3 and not s.continuous
    for R in s.discrete:
        assert rotation_angle(R) == pytest.approx(np.pi)


def test_square_prism_is_d4():
    s = detect(trimesh.creation.box((0.04, 0.04, 0.015)))
    assert s.label == "D4" and len(s.discrete) == 7


def test_cylinder_is_continuous_with_a_flip():
    s = detect(trimesh.creation.cylinder(radius=0.02, height=0.05, sections=64))
    assert s.label == "continuous+flip"
    np.testing.assert_allclose(np.abs(s.continuous[0]), [0, 0, 1], atol=1e-6)


def test_asymmetric_shape_has_no_symmetry():
    # a box with a corner notch: no rotation maps it onto itself
    mesh = trimesh.creation.box((0.05, 0.03, 0.02)).difference(
        trimesh.creation.box((0.02, 0.02, 0.03), transform=trimesh.transformations.translation_matrix([0.02, 0.012, 0]))
    )
    assert detect(mesh).label == "none"


@pytest.mark.parametrize("name, label", [
    ("holed_block", "none"), ("l_bracket", "none"), ("t_pipe", "C2"),
    ("flanged_cylinder", "continuous"), ("knob_plate", "C4"),
])
def test_builtin_symmetries(name, label):
    assert load_part(name).symmetry.label == label


def test_every_listed_rotation_maps_the_part_onto_itself(rng):
    part = load_part("knob_plate")
    rotations = part.symmetry.rotations()
    np.testing.assert_array_equal(rotations[0], np.eye(3))
    points, _ = trimesh.sample.sample_surface(part.mesh, 300, seed=1)
    for R in rotations[1:]:
        _, dist, _ = part.mesh.nearest.on_surface(points @ R.T)
        assert dist.max() < 2e-4


def test_continuous_rotations_are_sampled_at_the_requested_step():
    part = load_part("flanged_cylinder")
    assert len(part.symmetry.rotations(continuous_step_deg=30.0)) == 12


@pytest.mark.parametrize("name, label", [("t_pipe", "C2"), ("flanged_cylinder", "continuous"), ("knob_plate", "C4")])
def test_symmetry_is_found_in_any_frame(tmp_path, name, label):
    """A user's mesh comes in its own frame: rotate and shift a built-in, write it, read it."""
    from scenes.solids import design_mesh
    from scenes.transforms import make_transform, random_rotation

    R = random_rotation(np.random.default_rng(7))
    mesh = design_mesh(name)
    mesh.apply_transform(make_transform(R, [0.1, -0.2, 0.3]))
    mesh.apply_scale(1000.0)
    path = tmp_path / f"{name}_rotated.stl"
    mesh.export(path)
    part = load_part(str(path), units="mm")
    assert part.symmetry.label == label
    if part.symmetry.continuous:
        np.testing.assert_allclose(np.abs(part.symmetry.continuous[0] @ (R @ [0, 0, 1])), 1.0, atol=1e-4)
    else:
        points, _ = trimesh.sample.sample_surface(part.mesh, 200, seed=2)
        for Rs in part.symmetry.discrete:
            _, dist, _ = part.mesh.nearest.on_surface(points @ Rs.T)
            assert dist.max() < 2e-4
