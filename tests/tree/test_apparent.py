"""Apparent shapes and shape groups, against labels worked out without ray casting."""

import numpy as np
import pytest
import trimesh

from scenes.part import make_part
from scenes.recipe import RigSpec
from tree.apparent import Sensor, Viewer, apparent_shapes
from tree.dome import dodecahedral_dome, viewer_frame
from tree.groups import concave_cylinders, shape_groups
from vision.features import mask_moments


@pytest.fixture(scope="module")
def cube():
    return make_part(trimesh.creation.box((0.04, 0.04, 0.04)), name="cube", source="test")


@pytest.fixture(scope="module")
def sensor():
    return Sensor.from_rig(RigSpec())


def analytic_label(part, sensor, direction):
    """A convex part casts no shadow on itself: a face is detectable when it faces the viewer
    and every light, brightly enough (the needle map's thresholds); the label is the majority
    over the three rotations about the view that apparent_shapes takes."""
    from tree.apparent import ROLLS_DEG

    S = np.asarray(sensor.light_dirs)
    c = np.cos(np.radians(sensor.max_incidence_deg))
    votes = np.zeros(len(part.faces), int)
    for roll in np.radians(ROLLS_DEG):
        turn = np.array([[np.cos(roll), np.sin(roll), 0], [-np.sin(roll), np.cos(roll), 0], [0, 0, 1.0]])
        R = turn @ viewer_frame(direction)
        for f in part.faces:
            n = R @ np.asarray(f.direction)
            votes[f.id] += bool(-n[2] >= c and (n @ S.T >= c).all()
                                and (sensor.albedo * (n @ S.T) >= sensor.min_radiance).all())
    return votes * 2 > len(ROLLS_DEG)


def test_a_cube_seen_from_the_dome_matches_the_labels_worked_out_by_hand(cube, sensor):
    dome = dodecahedral_dome()
    shapes = apparent_shapes(cube, sensor, dome.centres)
    for s in shapes:
        assert np.array_equal(s.label, analytic_label(cube, sensor, s.direction))
    viewer = Viewer(cube, sensor)
    groups = shape_groups(cube, shapes, viewer)
    expected = {tuple(analytic_label(cube, sensor, d)) for d in dome.centres}
    assert {tuple(g.label) for g in groups} == expected
    assert sum(len(g.members) for g in groups) == 60
    # head-on, a face's image is the face, 40 x 40 mm, magnified by its being 2 cm nearer than
    # the mass centre, where the pixel is measured
    head_on = viewer.apparent_shape(viewer.view([0, 0, 1.0]))
    assert head_on.label.sum() == 1
    magnification = sensor.distance / (sensor.distance - 0.02)
    assert head_on.detectable_area.sum() == pytest.approx((0.04 * magnification) ** 2, rel=0.02)


def test_representative_attitude_puts_the_major_axis_on_x(sensor):
    bar = make_part(trimesh.creation.box((0.06, 0.02, 0.01)), name="bar", source="test")
    viewer = Viewer(bar, sensor)
    shapes = apparent_shapes(bar, sensor, dodecahedral_dome().centres)
    groups = shape_groups(bar, shapes, viewer)
    top = groups[0]  # the largest: the 60 x 20 face
    assert top.representative is not None and top.sectional_area == pytest.approx(0.06 * 0.02, rel=0.15)
    view = viewer.view(-top.R_cam_obj[2], R_cam_obj=top.R_cam_obj)
    m = mask_moments(view.detectable)
    assert abs(np.degrees(m.major_axis)) < 1.0
    # the bar's long edge (object x) lies along the image x
    assert abs(top.R_cam_obj[0] @ [1.0, 0, 0]) > 0.9


def test_the_inside_of_a_hole_is_found():
    ring = trimesh.creation.annulus(r_min=0.01, r_max=0.02, height=0.01)
    part = make_part(ring, name="ring", source="test")
    inner = concave_cylinders(part)
    kinds = {f.id: (f.kind, f.radius) for f in part.faces}
    assert len(inner) == 1 and kinds[next(iter(inner))][0] == "cylinder"
    assert kinds[next(iter(inner))][1] == pytest.approx(0.01, rel=0.02)


def test_mask_moments_of_a_known_rectangle():
    mask = np.zeros((40, 60), bool)
    mask[10:20, 5:45] = True  # 40 wide, 10 high
    m = mask_moments(mask)
    assert m.area == 400 and np.allclose(m.centroid, [24.5, 14.5])
    assert m.second == pytest.approx([(40**2 - 1) / 12, 0.0, (10**2 - 1) / 12])
    assert m.major_axis == pytest.approx(0.0) and m.elongation == pytest.approx(99 / 1599)


def test_groups_a_symmetry_maps_onto_each_other_are_twins(cube, sensor):
    from scenes.symmetry import Symmetry

    viewer = Viewer(cube, sensor)
    dome = dodecahedral_dome()
    groups = shape_groups(cube, apparent_shapes(cube, sensor, dome.centres), viewer)
    from tree.groups import symmetric_twins

    assert len(set(symmetric_twins(groups, dome, Symmetry()).values())) == len(groups)  # no symmetry: all apart
    # the cube's half turn about z maps the +x face's views onto the -x face's
    half = Symmetry(discrete=(np.diag([-1.0, -1.0, 1.0]),))
    twins = symmetric_twins(groups, dome, half)
    single = {int(np.flatnonzero(g.label)[0]): g.index for g in groups if g.label.sum() == 1}
    x_pos, x_neg = (next(f.id for f in cube.faces if np.allclose(f.direction, d)) for d in ([1, 0, 0], [-1, 0, 0]))
    assert twins[single[x_pos]] == twins[single[x_neg]]
    assert len(set(twins.values())) < len(groups)
