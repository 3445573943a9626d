"""Edge maps on images with known edges, ground-truth discontinuities, and the scores."""

import math

import numpy as np
import pytest
import trimesh

from scenes.errors import InputError
from vision.edges import edge_map, edge_scores, truth_edges


def steps(H=40, W=60, vertical=True, lights=(0, 1, 2)):
    img = np.full((3, H, W), 0.2, dtype=np.float32)
    for l in lights:
        if vertical:
            img[l, :, W // 2:] = 0.6  # brighter to the right
        else:
            img[l, H // 2:, :] = 0.6  # brighter below
    return img


def test_a_vertical_step_is_found_where_it_is_and_points_right():
    em = edge_map(steps())
    cols = np.nonzero(em.edges[5:-5].any(axis=0))[0]
    assert set(cols) <= {29, 30} and em.edges[5:-5, 29:31].any(axis=1).all()
    assert np.allclose(em.direction[em.edges], 0.0, atol=0.05)  # gradient towards +u


def test_a_horizontal_step_points_down():
    em = edge_map(steps(vertical=False))
    rows = np.nonzero(em.edges[:, 5:-5].any(axis=1))[0]
    assert set(rows) <= {19, 20}
    assert np.allclose(em.direction[em.edges], math.pi / 2, atol=0.05)  # gradient towards +v (down)


def test_an_edge_seen_under_one_light_only():
    em = edge_map(steps(lights=(1,)))
    assert em.per_light[1].any() and not em.per_light[0].any() and not em.per_light[2].any()
    assert np.array_equal(em.edges, em.per_light[1])


def test_the_log_domain_makes_dim_and_bright_steps_alike():
    bright = edge_map(steps() * 10).edges
    assert np.array_equal(bright, edge_map(steps()).edges)


def test_noise_alone_gives_no_edges():
    rng = np.random.default_rng(1)
    img = (0.3 * (1 + 0.01 * rng.standard_normal((3, 50, 50)))).astype(np.float32)  # 1% noise
    assert not edge_map(img).edges.any()


def test_truth_edges_keep_steep_smooth_surfaces_and_mark_steps():
    H, W = 10, 20
    u = np.arange(W)
    ramp = np.tile(0.8 + 0.01 * u, (H, 1))  # 10 mm per pixel, but smooth: no edge
    normals = np.zeros((H, W, 3))
    normals[..., 2] = -1
    ids = np.zeros((H, W), np.int32)
    assert not truth_edges(ramp, normals, ids).any()
    step = ramp.copy()
    step[:, 10:] += 0.05
    e = truth_edges(step, normals, ids)
    assert set(np.nonzero(e.any(axis=0))[0]) == {9, 10}
    ids[:, 15:] = 1
    assert truth_edges(ramp, normals, ids)[:, 14:16].all()


def test_rendered_box_outline_is_recalled():
    from sim.render import Renderer
    from sim.rig import Quality, build_rig
    from scenes.recipe import RigSpec
    from tests.sim.test_render import camera, flat, plane

    box = trimesh.creation.box(extents=(0.06, 0.04, 0.03))
    box.apply_transform(trimesh.transformations.rotation_matrix(0.4, [0, 0, 1]))
    box.apply_translation([0.01, 0.0, 0.015])
    cam = camera(size=(160, 120))
    _, lights = build_rig(RigSpec(), "preview")
    r = Renderer([flat(0, box, albedo=0.7), plane(albedo=0.3)], [cam], lights, Quality("t", 160, 120, 16, 3))
    images = np.stack([r.image(0, l, seed=l) for l in range(3)])
    gt = r.ground_truth(0)
    truth = truth_edges(gt.depth, gt.normals, gt.instances)
    recall, _ = edge_scores(edge_map(images).edges, truth & (gt.instances == 0))
    assert recall > 0.9


def test_edge_scores_on_known_masks():
    truth = np.zeros((10, 10), bool)
    truth[5, :] = True
    found = np.zeros((10, 10), bool)
    found[6, :5] = True  # one pixel off: within tolerance
    found[0, 0] = True  # far from any true edge
    recall, precision = edge_scores(found, truth, tolerance=1.5)
    assert recall == pytest.approx(0.6)  # columns 0-5 are within 1.5 px of a found pixel
    assert precision == pytest.approx(5 / 6)
    with pytest.raises(InputError, match="expected the same"):
        edge_scores(found, truth[:5])


@pytest.mark.parametrize("images, kwargs, message", [
    (np.zeros((4, 4)), {}, r"images: shape \(4, 4\); expected \(L, H, W\)"),
    (np.zeros((3, 4, 4), np.uint8), {}, "expected finite, non-negative linear float"),
    (-np.ones((3, 4, 4)), {}, "expected finite, non-negative linear float"),
    (np.zeros((3, 4, 4)), {"low": 0.3, "high": 0.1}, "expected 0 < low <= high"),
    (np.zeros((3, 4, 4)), {"sigma": 0}, "expected both positive"),
])
def test_bad_inputs_are_refused(images, kwargs, message):
    with pytest.raises(InputError, match=message):
        edge_map(images, **kwargs)


def test_scores_without_edges_are_none():
    empty = np.zeros((5, 5), bool)
    assert edge_scores(empty, empty) == (None, None)
