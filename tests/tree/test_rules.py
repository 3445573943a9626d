"""Measured rule adoption on observations with a known answer."""

import numpy as np
import pytest

from scenes.errors import InputError
from tree.rules import build_classification


def obs(rng, area, elongation, regions, n=12, spread=0.02):
    return [{"L1": np.array([area, elongation]) + rng.normal(0, spread * np.array([area, 0.1])),
             "L6": np.array([regions, 0.0, 0.0]), "L4": np.array([1.0, 0, 0, 0])} for _ in range(n)]


def test_the_most_decisive_rule_is_adopted_first_and_every_attitude_is_isolated():
    rng = np.random.default_rng(3)
    samples = {0: obs(rng, 0.05, 0.5, 0), 1: obs(rng, 0.03, 0.5, 0), 2: obs(rng, 0.05, 0.2, 1)}
    root = build_classification(samples, rules=("L1", "L4", "L6"))
    # attitude 2 alone has a brother region: L6 splits it off with the full margin
    assert root.kind == "split" and root.rule == "L6" and root.margin == pytest.approx(1.0)
    lone, rest = root.children
    assert lone.attitudes == (0, 1) or rest.attitudes == (0, 1)
    inner = lone if lone.attitudes == (0, 1) else rest
    assert inner.rule == "L1" and inner.component == 0 and 0.03 < inner.threshold < 0.05
    assert sorted(n.attitudes for n in root.nodes() if n.kind == "leaf") == [(0,), (1,), (2,)]
    # routing an observation follows the thresholds to its own attitude
    for a, s in samples.items():
        node = root
        while node.kind == "split":
            node = node.route(s[0])
        assert node.attitudes == (a,)


def test_attitudes_no_rule_separates_are_said_to_be_so():
    rng = np.random.default_rng(4)
    samples = {0: obs(rng, 0.05, 0.5, 0), 1: obs(rng, 0.05, 0.5, 0), 2: obs(rng, 0.02, 0.5, 0)}
    root = build_classification(samples, rules=("L1", "L4", "L6"))
    ambiguous = [n for n in root.nodes() if n.kind == "ambiguous"]
    assert len(ambiguous) == 1 and ambiguous[0].attitudes == (0, 1)
    assert "no rule separates S1, S2" in ambiguous[0].reason and "beyond the scope" in ambiguous[0].reason
    with pytest.raises(InputError, match="no observation"):
        build_classification({0: []})


def _face_view(points_mm, turn_deg, tilt_deg=0.0):
    """RegionView of a planar face (polygon in mm, in its own plane) turned by ``turn`` in the
    image and tilted about the image y axis, seen orthographically-ish at 0.5 mm per pixel."""
    import cv2

    from vision.interpretation import region_view

    H = W = 200
    pix, f = 0.0005, 1700.0
    t, tilt = np.radians(turn_deg), np.radians(tilt_deg)
    R2 = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    p = (np.asarray(points_mm, dtype=np.float64) * 1e-3) @ R2.T
    p[:, 0] *= np.cos(tilt)  # foreshortened along x
    mask = np.zeros((H, W), np.uint8)
    cv2.fillPoly(mask, [np.round(p / pix + [W / 2, H / 2]).astype(np.int32)], 1)
    labels = mask.astype(np.int32)
    n = np.array([np.sin(tilt), 0.0, -np.cos(tilt)])
    normals = np.broadcast_to(n, (H, W, 3)).copy()
    depth = np.full((H, W), pix * f)
    K = np.array([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1.0]])
    return region_view(labels, 1, normals, depth, K)


@pytest.mark.parametrize("name, polygon", [
    ("pentagon", [(-30, -15), (25, -20), (35, 5), (0, 25), (-25, 10)]),
    ("L", [(-30, -25), (30, -25), (30, -12), (-18, -12), (-18, 25), (-30, 25)]),  # mass centre outside it
])
@pytest.mark.parametrize("tilt", [0.0, 40.0])
def test_the_rotation_rules_find_a_turned_face(name, polygon, tilt):
    from vision.attitude import determine_axis
    from vision.features import plane_angle

    model = _face_view(polygon, 0.0, tilt)
    if name == "L":
        assert model.coverage < 0.9  # not star-shaped about its mass centre: the canonical axis is used
    alpha = plane_angle(model.axis, model.mean_normal)
    for turn in (35.0, 150.0, -100.0):
        seen = _face_view(polygon, turn, tilt)
        got = determine_axis(seen, model, alpha)
        # the model's axis taken into the face plane, turned by `turn` there, and seen again
        a, k = model.axis, np.cos(np.radians(tilt))
        c, s = np.cos(np.radians(turn)), np.sin(np.radians(turn))
        d = np.array([[c, -s], [s, c]]) @ np.array([np.cos(a) / k, np.sin(a)])
        want = np.arctan2(d[1], d[0] * k)
        assert abs(np.angle(np.exp(1j * (got - want)))) < np.radians(4), (name, tilt, turn, np.degrees(got))
