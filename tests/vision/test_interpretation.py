"""Reading a region with a work model: the candidates (A1 + A4 + A3 first, A7's turns of a
cylindrical region) and the brother regions' test (A3), with known answers."""

import numpy as np
import pytest

from scenes.errors import InputError
from scenes.transforms import axis_angle_matrix
from vision.attitude import rotation_angle_deg
from vision.edge_distribution import EdgeModels
from vision.interpretation import (A7_TURNS_DEG, Interpretation, RegionView, WorkRegion, brother_support,
                                   choose_by_brothers, class_misfit, interpretations, keep_by_misfit, needle_misfit)

NO_EDGES = EdgeModels(np.zeros((0, 3)), ())


NO_CLASSES = np.full((4, 3), np.nan)


def work_region(index, normal, axis, centre, *, surface=(1.0, 0.0, 0.0, 0.0), size=0.02, needles=None,
                class_centres=NO_CLASSES):
    needles = np.asarray(normal, float)[None] if needles is None else np.asarray(needles, float)
    return WorkRegion(index, np.array([size, 0.3]), np.asarray(normal, float), np.asarray(axis, float), 0.0,
                      np.ones(72), 0.5, 0.0, NO_EDGES, np.asarray(centre, float), np.asarray(surface, float), needles,
                      np.asarray(class_centres, float))


def seen(mean_normal, axis, centre, *, size=0.02, needles=None, class_centres=NO_CLASSES):
    """A region view that gives its canonical axis to A4 (coverage under 0.9) and no skew."""
    needles = np.asarray(mean_normal, float)[None] if needles is None else np.asarray(needles, float)
    return RegionView(np.array([size, 0.3]), np.asarray(mean_normal, float), float(axis), np.ones(72), 0.5, 0.0,
                      np.ones((3, 3), bool), np.array([1.0, 1.0]), 0.001, np.asarray(centre, float),
                      np.array([1.0, 0.0, 0.0, 0.0]), needles, np.asarray(class_centres, float))


def test_the_brother_regions_tell_the_right_end():
    # the target face (normal +z of the object) with a brother region 30 mm along its axis +x
    target = work_region(0, [0, 0, 1], [1, 0, 0], [0, 0, 0.01])
    brother = work_region(1, [0, 0, 1], [1, 0, 0], [0.03, 0, 0.0])
    R = np.diag([1.0, -1.0, -1.0])  # the camera looks down the object's -z: the face is seen square-on
    t = np.array([0.0, 0.0, 0.85])
    obs_target = seen(R @ target.normal, 0.0, R @ target.centre + t)
    obs_brother = seen(R @ brother.normal, 0.0, R @ brother.centre + t)
    right = Interpretation(target, R, 0.0)
    turned = Interpretation(target, R @ axis_angle_matrix([0, 0, 1], np.pi), np.pi)
    regions = [target, brother]
    assert brother_support([obs_brother], obs_target, right, regions) == 1.0
    assert brother_support([obs_brother], obs_target, turned, regions) == 0.0
    kept, supports = choose_by_brothers([obs_brother], obs_target, [turned, right], regions)
    assert kept == [1] and supports == (0.0, 1.0)
    # no brother seen: the rule says nothing, and every candidate is kept
    assert np.isnan(brother_support([], obs_target, right, regions))
    assert choose_by_brothers([], obs_target, [turned, right], regions)[0] == [0, 1]


def test_a_cylindrical_region_also_gets_a7_turns_about_its_axis():
    n, a = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])  # a cylinder along x, seen on top
    flat = work_region(0, n, a, [0, 0, 0])
    curved = work_region(0, n, a, [0, 0, 0], surface=(0.1, 0.9, 0.0, 0.0))
    view = seen([0.0, 0.0, -1.0], 0.0, [0, 0, 0.85])
    plain = interpretations(view, [flat])
    assert [c.rule for c in plain] == ["A4", "A4"]  # both ends of the one axis
    turned = interpretations(view, [curved])
    a7 = [c for c in turned if c.rule == "A7"]
    assert turned[0].rule == "A4" and len(a7) == 2 * len(A7_TURNS_DEG)
    # each turn reads the observed normal as another normal of the cylinder: R maps it onto the view's
    for c, turn in zip(a7[0::2], A7_TURNS_DEG):
        assert np.allclose(c.R_cam_obj @ (axis_angle_matrix(a, np.radians(turn)) @ n), view.mean_normal, atol=1e-9)
        assert np.isclose(rotation_angle_deg(c.R_cam_obj, turned[0].R_cam_obj), abs(turn))
    assert len(interpretations(view, [curved], turns=False)) == 2
    with pytest.raises(InputError, match="regions: none"):
        interpretations(view, [])


def test_a_work_model_without_its_region_entries_is_refused():
    with pytest.raises(InputError, match="no 'region0_inertia'"):
        WorkRegion.from_work_model({"L1": np.ones(2)}, 0)
    assert WorkRegion.all_of({"L1": np.ones(2)}) == []


def test_a2_and_a5_measure_how_far_a_candidate_puts_the_normals_and_the_surface_classes():
    # a face with two facets 30 deg apart (normals about the y axis), and its surface classes' points
    model_needles = np.array([[0.0, 0.0, 1.0], [np.sin(np.radians(30)), 0.0, np.cos(np.radians(30))]])
    classes = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [np.nan] * 3, [np.nan] * 3])  # planar, cylindrical
    region = work_region(0, [0, 0, 1], [1, 0, 0], [0.01, 0, 0], needles=model_needles, class_centres=classes)
    R = np.diag([1.0, -1.0, -1.0])
    t = np.array([0.0, 0.0, 0.85])
    view = seen(R @ region.normal, 0.0, R @ region.centre + t, needles=model_needles @ R.T,
                class_centres=classes @ R.T + t)
    right = Interpretation(region, R, 0.0)
    turned = Interpretation(region, R @ axis_angle_matrix([0, 0, 1], np.pi), np.pi)  # half a turn about z
    assert needle_misfit(view, right) == pytest.approx(0.0, abs=1e-6)
    # turned, the flat facet stays and the tilted one lands 60 deg from itself, 30 from the flat one
    assert needle_misfit(view, turned) == pytest.approx(15.0, abs=1e-6)
    assert class_misfit(view, right) == pytest.approx(0.0, abs=1e-12)
    assert class_misfit(view, turned) == pytest.approx(0.02, abs=1e-9)  # both class points 20 mm off
    one_class = seen(view.mean_normal, 0.0, view.centre,
                     class_centres=np.vstack([classes[:1] @ R.T + t, NO_CLASSES[1:]]))
    assert np.isnan(class_misfit(one_class, right))
    assert keep_by_misfit([1.0, 1.5, 5.0, np.nan], 1.0) == [0, 1, 3]  # what it cannot measure stays
    assert keep_by_misfit([np.nan, np.nan], 1.0) == [0, 1]


def test_a7_turns_a_short_wide_cylinder_patch_about_the_cylinder_not_its_own_long_axis():
    # a patch of a cylinder along x whose canonical axis runs across it (along y)
    arc = np.radians(np.linspace(-40, 40, 9))
    needles = np.stack([np.zeros_like(arc), np.sin(arc), np.cos(arc)], axis=1)
    region = work_region(0, [0, 0, 1], [0, 1, 0], [0, 0, 0], surface=(0.0, 1.0, 0.0, 0.0), needles=needles)
    assert abs(region.turn_axis @ [1.0, 0.0, 0.0]) == pytest.approx(1.0)
    view = seen([0.0, 0.0, -1.0], np.pi / 2, [0, 0, 0.85])
    a7 = [c for c in interpretations(view, [region]) if c.rule == "A7"]
    for c, turn in zip(a7[0::2], A7_TURNS_DEG):
        Q = axis_angle_matrix(region.turn_axis, np.radians(turn))
        assert np.allclose(c.R_cam_obj @ (Q @ region.normal), view.mean_normal, atol=1e-9)
        # the cylinder's axis stays where A1 + A4 put it: a turn about it, not about the patch's axis
        assert np.isclose(abs((c.R_cam_obj @ region.turn_axis) @ (a7[0].R_cam_obj @ region.turn_axis)), 1.0)
