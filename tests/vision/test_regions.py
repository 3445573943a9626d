"""Regions of the binary map: labelling, splitting at orientation and albedo jumps, moments."""

import math

import numpy as np
import pytest

from scenes.errors import InputError
from vision.regions import label_regions, region_scores


def tilted(angle_deg, axis=0):
    a = math.radians(angle_deg)
    n = np.array([0.0, 0.0, -1.0])
    n[axis] = math.sin(a)
    n[2] = -math.cos(a)
    return n


def test_two_touching_boxes_with_different_orientations_are_two_regions():
    H, W = 30, 40
    solved = np.zeros((H, W), bool)
    solved[5:25, 5:35] = True  # one connected blob of the binary map
    normals = np.zeros((H, W, 3))
    normals[:, :20] = tilted(10)
    normals[:, 20:] = tilted(-30)  # the second box's top, tilted the other way
    labels, regions = label_regions(solved, normals)
    assert len(regions) == 2
    assert len(np.unique(labels[5:25, 5:20])) == 1 and len(np.unique(labels[5:25, 20:35])) == 1
    assert labels[10, 10] != labels[10, 30] and labels[0, 0] == 0
    # the same blob with one orientation stays one region
    labels, regions = label_regions(solved, np.broadcast_to(tilted(10), (H, W, 3)))
    assert len(regions) == 1 and regions[0].area == 20 * 30


def test_albedo_jump_splits_a_part_from_a_floor_facing_the_same_way():
    solved = np.ones((20, 20), bool)
    normals = np.broadcast_to(tilted(0), (20, 20, 3))
    albedo = np.full((20, 20), 0.35)
    albedo[5:15, 5:15] = 0.6
    labels, regions = label_regions(solved, normals, albedo)
    assert [r.area for r in regions] == [300, 100]
    labels, regions = label_regions(solved, normals)  # without albedo: one region
    assert len(regions) == 1


def test_region_moments_and_axis_of_an_inclined_bar():
    solved = np.zeros((60, 60), bool)
    v, u = np.mgrid[0:60, 0:60]
    # a bar 40 long and 6 wide along the direction 30 deg below the u axis (v down)
    a = math.radians(30)
    along = (u - 30) * math.cos(a) + (v - 30) * math.sin(a)
    across = -(u - 30) * math.sin(a) + (v - 30) * math.cos(a)
    solved[(np.abs(along) <= 20) & (np.abs(across) <= 3)] = True
    labels, (bar,) = label_regions(solved, np.broadcast_to(tilted(5), (60, 60, 3)))
    assert np.allclose(bar.centroid, [30, 30], atol=0.2)
    assert bar.major_axis == pytest.approx(a, abs=0.02)
    assert bar.elongation < 0.05
    assert np.allclose(bar.mean_normal, tilted(5))
    assert bar.area == solved.sum()


def test_small_pieces_are_dropped_and_labels_are_ordered_by_area():
    solved = np.zeros((20, 40), bool)
    solved[2:6, 2:6] = True  # 16 px
    solved[10:18, 10:20] = True  # 80 px
    solved[10:18, 25:30] = True  # 40 px
    labels, regions = label_regions(solved, np.broadcast_to(tilted(0), (20, 40, 3)), min_area=20)
    assert [r.area for r in regions] == [80, 40]
    assert labels[3, 3] == 0 and labels[12, 12] == 1 and labels[12, 27] == 2


def test_region_scores_on_known_masks():
    instances = np.full((10, 10), -2)
    instances[:, :5] = 0
    instances[:, 5:] = 1
    labels = np.zeros((10, 10), int)
    labels[:, :5] = 1  # instance 0 exactly
    labels[:5, 5:] = 2  # half of instance 1 ...
    labels[5:, 5:] = 3  # ... and its other half
    s = region_scores(labels, instances, [0, 1])
    assert s["best_iou"] == {0: 1.0, 1: 0.5}
    assert s["over_segmented"] == [1] and s["under_segmented"] == []
    merged = np.ones((10, 10), int)
    assert region_scores(merged, instances, [0, 1])["under_segmented"] == [1]


@pytest.mark.parametrize("solved, normals, albedo, message", [
    (np.ones((4, 4)), np.zeros((4, 4, 3)), None, r"solved: float64 array of shape \(4, 4\); expected \(H, W\) bool"),
    (np.ones((4, 4), bool), np.zeros((4, 3)), None, r"normals: shape \(4, 3\); expected \(4, 4, 3\)"),
    (np.ones((4, 4), bool), np.full((4, 4, 3), np.nan), None, "non-finite values where solved"),
    (np.ones((4, 4), bool), np.zeros((4, 4, 3)), np.zeros((4, 4)), "albedo: .*positive where solved"),
])
def test_bad_inputs_are_refused(solved, normals, albedo, message):
    with pytest.raises(InputError, match=message):
        label_regions(solved, normals, albedo)


def _planes_scene(planes, K, H=60, W=80):
    """Depth and normals of the nearest of several planes ``(n, d)``, ``n . X = d`` (camera frame)."""
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    ray = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(K).T
    z = np.full((H, W), np.inf)
    normals = np.zeros((H, W, 3))
    owner = np.full((H, W), -1)
    for k, (n, d, mask) in enumerate(planes):
        zk = d / (ray @ n)
        nearer = mask & (zk > 0) & (zk < z)
        z[nearer], normals[nearer], owner[nearer] = zk[nearer], n, k
    return z, normals, owner


K = np.array([[150.0, 0, 39.5], [0, 150.0, 29.5], [0, 0, 1]])


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def test_two_faces_of_one_part_meeting_in_a_convex_edge_are_grouped():
    # a roof ridge 0.5 m away along the image's v = 30 row: two faces tilted +-30 deg
    H, W = 60, 80
    v = np.mgrid[0:H, 0:W][0]
    up, down = unit([0, -math.sin(math.radians(30)), -math.cos(math.radians(30))]), \
        unit([0, math.sin(math.radians(30)), -math.cos(math.radians(30))])
    ridge = np.array([0.0, 0.0, 0.5])  # a point on the edge (image centre row)
    z, normals, owner = _planes_scene([(up, up @ ridge, v < 30), (down, down @ ridge, v >= 30)], K)
    solved = np.isfinite(z)
    faces, regions = label_regions(solved, normals)
    assert len(regions) == 2  # without depth: one region per face
    labels, regions = label_regions(solved, normals, depth=z, K=K)
    assert len(regions) == 1 and regions[0].area == H * W
    # the same two faces as a valley (concave: a part resting on another) stay apart
    z, normals, owner = _planes_scene([(down, down @ ridge, v < 30), (up, up @ ridge, v >= 30)], K)
    labels, regions = label_regions(np.isfinite(z), normals, depth=z, K=K)
    assert len(regions) == 2


def test_an_occluding_boundary_is_not_grouped():
    # a part's face 2 cm in front of another part's differently tilted face, touching in the image
    H, W = 60, 80
    u = np.mgrid[0:H, 0:W][1]
    front, back = unit([-0.5, 0, -1]), unit([0.5, 0, -1])
    edge = np.array([0.0, 0.0, 0.5])
    z, normals, owner = _planes_scene([(front, front @ edge, u < 40), (back, back @ (edge + [0, 0, 0.02]), u >= 40)], K)
    # from the camera this is a convex-looking pair, but the planes do not meet where they touch
    labels, regions = label_regions(np.isfinite(z), normals, depth=z, K=K)
    assert len(regions) == 2
    assert len(np.unique(labels[owner == 0])) == 1 and len(np.unique(labels[owner == 1])) == 1
    with pytest.raises(InputError, match="K: missing"):
        label_regions(np.isfinite(z), normals, depth=z)
    with pytest.raises(InputError, match="depth: shape"):
        label_regions(np.isfinite(z), normals, depth=z[:10], K=K)


def test_a_face_without_depth_keeps_its_region():
    solved = np.ones((40, 40), bool)
    normals = np.zeros((40, 40, 3))
    normals[:, :20] = tilted(30)
    normals[:, 20:] = tilted(-30)
    depth = np.full((40, 40), 0.5)
    depth[:, 20:] = np.nan  # stereo found nothing on the second face
    labels, regions = label_regions(solved, normals, depth=depth, K=K)
    assert len(regions) == 2 and (labels > 0).all()
    with pytest.raises(InputError, match="reach"):
        label_regions(solved, normals, depth=depth, K=K, reach=40)
