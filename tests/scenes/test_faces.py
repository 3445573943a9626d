"""Face segmentation and kind fitting on primitives with a known answer."""

import numpy as np
import pytest
import trimesh

from scenes.faces import segment_faces


def kinds(mesh):
    _, faces = segment_faces(mesh)
    return sorted(f.kind for f in faces), faces


def test_box_has_six_planar_faces_with_axis_normals():
    k, faces = kinds(trimesh.creation.box((0.03, 0.02, 0.01)))
    assert k == ["plane"] * 6
    normals = np.array([f.direction for f in faces])
    np.testing.assert_allclose(np.sort(np.abs(normals).sum(axis=1)), np.ones(6))
    areas = sorted(round(f.area * 1e6, 6) for f in faces)
    assert areas == [200.0, 200.0, 300.0, 300.0, 600.0, 600.0]


def test_cylinder_is_two_caps_and_one_cylinder_face():
    mesh = trimesh.creation.cylinder(radius=0.02, height=0.05, sections=64)
    k, faces = kinds(mesh)
    assert k == ["cylinder", "plane", "plane"]
    (side,) = [f for f in faces if f.kind == "cylinder"]
    assert side.radius == pytest.approx(0.02, rel=2e-3)
    np.testing.assert_allclose(np.abs(side.direction), [0, 0, 1], atol=1e-9)


def test_cone_side_is_a_cone():
    mesh = trimesh.creation.cone(radius=0.02, height=0.04, sections=64)
    k, _ = kinds(mesh)
    assert k == ["cone", "plane"]


def test_sphere_is_one_convex_sphere_face():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.03)
    k, faces = kinds(mesh)
    assert k == ["sphere"]
    assert faces[0].radius == pytest.approx(0.03, rel=0.01)
    np.testing.assert_allclose(faces[0].point, 0.0, atol=1e-6)


def test_torus_is_freeform():
    mesh = trimesh.creation.torus(major_radius=0.03, minor_radius=0.01, major_sections=64, minor_sections=32)
    k, _ = kinds(mesh)
    assert k == ["freeform"]


def test_face_ids_are_deterministic_and_ordered_by_first_triangle():
    mesh = trimesh.creation.box((0.03, 0.02, 0.01))
    ids_a, _ = segment_faces(mesh)
    ids_b, _ = segment_faces(mesh.copy())
    np.testing.assert_array_equal(ids_a, ids_b)
    _, first = np.unique(ids_a, return_index=True)
    assert list(np.argsort(first)) == list(range(6))
