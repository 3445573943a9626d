"""The edge work models and rule A6 on a step, whose two tops are rectangles symmetric about
their centres: the edges around a top tell which way round it lies."""

import numpy as np
import pytest
import trimesh

from scenes.part import make_part
from scenes.recipe import RigSpec
from scenes.transforms import axis_angle_matrix
from tree.apparent import Sensor, Viewer
from tree.dome import dodecahedral_dome, viewer_frame
from tree.edge_models import edge_models
from tree.observe import Noise, observe
from tree.compile import work_model
from tree.tree_file import Attitude
from vision.attitude import roll, rotation_angle_deg
from vision.edge_distribution import EdgeModels
from vision.interpretation import WorkRegion, choose, interpretations


@pytest.fixture(scope="module")
def step_view():
    """A step (two 25 x 30 mm tops 15 mm apart in height) seen nearly from above."""
    a = trimesh.creation.box((0.05, 0.03, 0.015))
    b = trimesh.creation.box((0.025, 0.03, 0.015))
    b.apply_translation((0.0125, 0, 0.015))
    part = make_part(a.union(b), name="step", source="test")
    s = Sensor.from_rig(RigSpec())
    viewer = Viewer(part, Sensor(s.light_dirs, 0.0005, s.distance))
    d = np.array([0.05, 0.1, 1.0]) / np.linalg.norm([0.05, 0.1, 1.0])
    rep_view = viewer.view(d, R_cam_obj=viewer_frame(d))
    model = observe(rep_view, dodecahedral_dome().centres, sensor=viewer.sensor)
    far = axis_angle_matrix(np.array([1.0, 0.0, 0.0]), np.radians(25)) @ d  # a second direction of the range
    return viewer, d, rep_view, model, edge_models(viewer, model, rep_view, [far, d])


def test_each_top_has_its_own_half_turn_edges(step_view):
    viewer, d, rep_view, model, models = step_view
    assert len(model.parts) == 2  # the two tops, split at the step (the lower one partly in its shadow)
    assert all(isinstance(m, EdgeModels) and len(m.dists) == 2 and len(m.dists[1]) >= 20 for m in models)
    # each work region's centre lies on its top face (a mean of points on a plane), in the object frame
    regions = WorkRegion.all_of(work_model(model, rep_view.R_cam_obj, models, viewer.sensor.distance))
    for r in regions:
        _, gap, _ = trimesh.proximity.closest_point(viewer.part.mesh, [r.centre])
        assert gap[0] < 0.0005 and abs(r.normal @ np.array([0.0, 0.0, 1.0])) > 0.99
        # its normals and its (planar) surface class's mean point are in the object frame too
        mean = r.needles.mean(axis=0)
        assert np.degrees(np.arccos(np.clip(mean @ r.normal / np.linalg.norm(mean), -1, 1))) < 3.0
        assert np.isfinite(r.class_centres[0]).all() and np.isnan(r.class_centres[1:]).all()
        _, gap, _ = trimesh.proximity.closest_point(viewer.part.mesh, [r.class_centres[0]])
        assert gap[0] < 0.0005
    assert abs(regions[0].centre[2] - regions[1].centre[2]) == pytest.approx(0.015, abs=0.0005)  # the step
    assert np.allclose(EdgeModels.from_arrays(*models[0].to_arrays()).dists[0].points, models[0].dists[0].points,
                       atol=5e-7, rtol=0)  # stored to a micrometre


def test_a6_finds_the_end_that_the_region_alone_leaves_open(step_view):
    viewer, d, rep_view, model, models = step_view
    # the work regions as the tree file stores them and the recognizer reads them back
    regions = WorkRegion.all_of(Attitude.from_dict(Attitude(0, d, rep_view.R_cam_obj, 0.0, d, d,
                                                            work_model(model, rep_view.R_cam_obj, models, viewer.sensor.distance), 1,
                                                            {}).to_dict()).work_model)
    decided = 0
    turns = np.arange(0.7, 5.3, 0.35)
    for turn in turns:
        # seen 5 deg away from the direction the edge models were made from, at another rotation
        off = axis_angle_matrix(np.array([np.cos(turn), np.sin(turn), 0.0]), np.radians(5)) @ d
        R_true = roll(turn) @ viewer_frame(off)
        seen = observe(viewer.view(off, R_cam_obj=R_true), dodecahedral_dome().centres, noise=Noise(),
                       rng=np.random.default_rng(int(turn * 100)), sensor=viewer.sensor)
        t = seen.target
        candidates = interpretations(t, regions)
        errors = [rotation_angle_deg(c.R_cam_obj, R_true) for c in candidates]
        assert min(errors) < 5 and sum(e > 150 for e in errors) >= 1  # the region alone: both ends are candidates
        choice = choose(*seen.edges(), t, candidates)
        if choice.decided:
            decided += 1
            assert errors[choice.index] < 5, f"turn {turn:.2f}: A6 chose {errors[choice.index]:.0f} deg off"
    assert decided >= 0.8 * len(turns)
