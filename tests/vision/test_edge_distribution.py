"""The edge distribution (rule A6): edges described in a region's face plane, the half-turn
edges of a symmetric region, and the search for them in an edge map, with known answers."""

import numpy as np
import pytest

from scenes.errors import InputError
from vision.edge_distribution import (EdgeDistribution, EdgeModels, choose_by_edges, common_edges, edge_distribution,
                                      edge_support, half_turn_edges, predict, thin)

FACING = np.array([0.0, 0.0, -1.0])  # a face square-on to the camera


def rectangle_with_marker(shape=(200, 200), marker_u=150):
    """Edges of a rectangle u 60..140, v 80..120 (symmetric about its centre) and of a line at
    u = ``marker_u`` beside its right end, with their gradient directions."""
    edges = np.zeros(shape, dtype=bool)
    direction = np.zeros(shape, dtype=np.float32)
    edges[80, 60:141] = edges[120, 60:141] = True
    direction[80, 60:141] = direction[120, 60:141] = np.pi / 2  # horizontal line: gradient along v
    edges[80:121, 60] = edges[80:121, 140] = True
    direction[81:120, 60] = direction[81:120, 140] = 0.0
    edges[85:116, marker_u] = True
    direction[85:116, marker_u] = np.pi
    return edges, direction, np.array([100.0, 100.0])


def test_only_the_edges_a_half_turn_does_not_repeat_are_kept():
    edges, direction, c = rectangle_with_marker()
    dist = edge_distribution(edges, direction, c, FACING, 0.001, 0.0, reach=0.08)
    assert len(dist) == int(edges.sum())
    ht = half_turn_edges(dist, tolerance=0.002)
    assert len(ht) == 31  # the marker line, nothing of the rectangle
    assert np.allclose(ht.points[:, 0], 0.050) and np.allclose(ht.tangents, np.pi / 2)
    # the marker is found where the right end predicts it, and not under a half turn
    assert edge_support(edges, direction, ht, c, FACING, 0.001, 0.0) == 1.0
    assert edge_support(edges, direction, ht, c, FACING, 0.001, np.pi) == 0.0


def test_edges_out_of_reach_or_of_another_direction_are_not_found():
    edges, direction, c = rectangle_with_marker()
    assert len(edge_distribution(edges, direction, c, FACING, 0.001, 0.0, reach=0.019)) == 0
    ht = half_turn_edges(edge_distribution(edges, direction, c, FACING, 0.001, 0.0, reach=0.08), tolerance=0.002)
    turned = direction.copy()
    turned[85:116, 150] = np.pi / 2  # the same pixels, but a horizontal edge line
    assert edge_support(edges, turned, ht, c, FACING, 0.001, 0.0) == 0.0
    shifted, _, _ = rectangle_with_marker(marker_u=153)  # 3 pixels off: beyond the search radius of 2
    assert edge_support(shifted, direction, ht, c, FACING, 0.001, 0.0) == 0.0


def test_predict_puts_the_edges_back_where_they_were_on_a_tilted_face():
    rng = np.random.default_rng(3)
    edges = rng.uniform(size=(120, 160)) < 0.02
    direction = rng.uniform(-np.pi, np.pi, size=edges.shape).astype(np.float32)
    normal = np.array([0.4, -0.3, -0.866])
    normal /= np.linalg.norm(normal)
    c = np.array([70.3, 55.8])
    dist = edge_distribution(edges, direction, c, normal, 0.0007, 0.7, reach=1.0)
    uv, lines = predict(dist, c, normal, 0.0007, 0.7)
    v, u = np.nonzero(edges)
    assert np.allclose(uv, np.stack([u, v], axis=1), atol=1e-9)
    # the predicted edge line is perpendicular to the gradient it came from
    assert np.allclose(np.cos(lines - direction[v, u]), 0.0, atol=1e-9)
    assert edge_support(edges, direction, dist, c, normal, 0.0007, 0.7) == 1.0


def test_choose_by_edges_takes_the_supported_candidate_and_keeps_the_first_when_undecided():
    edges, direction, c = rectangle_with_marker()
    ht = half_turn_edges(edge_distribution(edges, direction, c, FACING, 0.001, 0.0, reach=0.08), tolerance=0.002)
    models = EdgeModels(np.array([[0.0, 0.0, 1.0]]), (ht,))
    R = np.diag([1.0, -1.0, -1.0])  # viewer direction +z in the object frame
    R_turned = np.diag([-1.0, 1.0, -1.0])  # the same, half a turn about the view
    both = [(models, R_turned, np.pi), (models, R, 0.0)]
    choice = choose_by_edges(edges, direction, both, c, FACING, 0.001)
    assert choice.decided and choice.index == 1 and choice.supports == (0.0, 1.0)
    # the right attitude found twice is not its own rival
    choice = choose_by_edges(edges, direction, both + [(models, R, 0.0)], c, FACING, 0.001)
    assert choice.decided and choice.index == 1
    blank = np.zeros_like(edges)
    choice = choose_by_edges(blank, direction, both, c, FACING, 0.001)
    assert not choice.decided and choice.index == 0
    few = EdgeModels(np.array([[0.0, 0.0, 1.0]]), (thin(ht, 5),))
    choice = choose_by_edges(edges, direction, [(few, R_turned, np.pi), (few, R, 0.0)], c, FACING, 0.001)
    assert not choice.decided and np.isnan(choice.supports).all()


def test_edges_seen_under_most_rotations_are_kept():
    a = EdgeDistribution(np.array([[0.0, 0.0], [0.01, 0.0], [0.02, 0.0]]), np.array([0.0, 1.0, 2.0]))
    b = EdgeDistribution(np.array([[0.0, 0.0005], [0.01, 0.0]]), np.array([0.1, 1.0 + np.pi / 2]))
    kept = common_edges([a, b, EdgeDistribution(np.zeros((0, 2)), np.zeros(0))], tolerance=0.001)
    assert np.allclose(kept.points, [[0.0, 0.0]])  # the second agrees in place, not in direction


def test_edge_models_round_trip_and_pick_the_nearest_direction():
    rng = np.random.default_rng(0)
    dists = tuple(EdgeDistribution(rng.normal(size=(n, 2)), rng.uniform(0, np.pi, n)) for n in (3, 0, 5))
    dirs = np.eye(3)
    m = EdgeModels.from_arrays(*EdgeModels(dirs, dists).to_arrays())
    assert [len(d) for d in m.dists] == [3, 0, 5]
    # stored to a micrometre and 1e-4 rad
    assert np.allclose(m.dists[2].points, dists[2].points, atol=5e-7, rtol=0)
    assert np.allclose(m.dists[0].tangents, dists[0].tangents, atol=5e-5, rtol=0)
    assert np.array_equal(EdgeModels.from_arrays(*m.to_arrays()).dists[2].points, m.dists[2].points)  # then exact
    assert m.nearest([0.1, 0.2, 0.9]) is m.dists[2]
    with pytest.raises(InputError, match="3 directions, 2 counts"):
        EdgeModels.from_arrays(dirs.ravel(), [3, 5], m.to_arrays()[2])


def test_bad_inputs_are_refused():
    edges, direction, c = rectangle_with_marker()
    with pytest.raises(InputError, match="expected an \\(H, W\\) bool edge map"):
        edge_distribution(edges.astype(np.uint8), direction, c, FACING, 0.001, 0.0, reach=0.1)
    with pytest.raises(InputError, match="expected an \\(H, W\\) bool edge map"):
        edge_support(edges, direction[:10], EdgeDistribution(np.zeros((1, 2)), np.zeros(1)), c, FACING, 0.001, 0.0)
    with pytest.raises(InputError, match="pixel: -1"):
        edge_distribution(edges, direction, c, FACING, -1, 0.0, reach=0.1)
    with pytest.raises(InputError, match="less than 87 deg"):
        edge_distribution(edges, direction, c, [1.0, 0.0, 0.0], 0.001, 0.0, reach=0.1)


def test_a_tilted_face_gives_its_edges_in_metres_of_the_face_plane():
    # A face 40 deg from square-on, seen orthographically: each pixel offset lifted onto the plane
    # in 3-D, then measured along the axis (lifted too) and along axis x normal (the cross
    # direction, +v for an axis along +u on a face square-on) must be what edge_distribution says.
    from vision.attitude import lift_axis

    n = np.array([np.sin(np.radians(40)) * np.cos(0.3), np.sin(np.radians(40)) * np.sin(0.3), -np.cos(np.radians(40))])
    pixel, axis, c = 0.0005, 1.1, np.array([50.0, 40.0])
    edges = np.zeros((80, 100), dtype=bool)
    direction = np.zeros(edges.shape, dtype=np.float32)
    pts = [(62, 31), (20, 70), (55, 45), (90, 10)]
    for u, v in pts:
        edges[v, u] = True
    dist = edge_distribution(edges, direction, c, n, pixel, axis, reach=1.0)
    e0 = lift_axis(axis, n)
    e1 = np.cross(e0, n)
    v, u = np.nonzero(edges)
    X = np.stack([(u - c[0]) * pixel, (v - c[1]) * pixel, np.zeros(len(u))], axis=1)
    X[:, 2] = -(X[:, :2] @ n[:2]) / n[2]  # onto the plane through the mass centre
    assert np.allclose(dist.points, np.stack([X @ e0, X @ e1], axis=1), atol=1e-12)
    # gradient along u (direction 0): the edge line runs along the image v axis, lifted onto the plane
    t3 = lift_axis(np.pi / 2, n)
    assert np.allclose(dist.tangents, np.arctan2(t3 @ e1, t3 @ e0) % np.pi, atol=1e-9)


def test_matching_edges_agrees_with_a_brute_force_search():
    from vision.edge_distribution import _matched

    rng = np.random.default_rng(5)
    other = EdgeDistribution(rng.uniform(0, 0.01, size=(400, 2)), rng.uniform(0, np.pi, 400))  # dense: > 16 near
    pts, tang = rng.uniform(0, 0.01, size=(300, 2)), rng.uniform(0, np.pi, 300)
    got = _matched(pts, tang, other, tolerance=0.0012, angle_deg=20.0)
    d = np.linalg.norm(pts[:, None] - other.points[None], axis=2)
    diff = np.abs((tang[:, None] - other.tangents[None] + np.pi / 2) % np.pi - np.pi / 2)
    assert np.array_equal(got, ((d <= 0.0012) & (diff <= np.radians(20))).any(axis=1))
    # a point exactly at the tolerance counts
    one = EdgeDistribution(np.array([[0.001, 0.0]]), np.array([0.0]))
    assert _matched(np.zeros((1, 2)), np.zeros(1), one, tolerance=0.001, angle_deg=20.0).all()
