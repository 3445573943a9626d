"""L5's and L7's adoption on scores with a known answer: the edges split off what they tell
apart and leave the rest ambiguous; L7 is tried where L5 fails; a group is chosen only by a
decisive margin."""

import numpy as np

from tree.edge_rules import _separate
from tree.rules import RULE_NAMES
from vision.interpretation import best_attitude, best_group


def features(elongation):
    """One observation's features: every rule's vector alike but L1's elongation."""
    return {**{r: np.array([1.0, 2.0]) for r in RULE_NAMES}, "L1": np.array([1.0, elongation])}


NAN = float("nan")
NO_CLASSES = {0: NAN, 1: NAN, 2: NAN}  # L7 cannot say: no surface classes to place


def scored_set(n=10, l7=None):
    """Class 0 explained best by its own edges (L5); classes 1 and 2 explained equally by theirs.
    ``l7``: per class, the L7 scores of its observations (default: none)."""
    rows = []
    for i in range(n):
        rows.append((0, i % 2, {"L5": {0: 0.8, 1: 0.2, 2: 0.25}, "L7": (l7 or {}).get(0, NO_CLASSES)}))
        rows.append((1, i % 2, {"L5": {0: 0.2, 1: 0.5, 2: 0.5}, "L7": (l7 or {}).get(1, NO_CLASSES)}))
        rows.append((2, i % 2, {"L5": {0: 0.1, 1: 0.45, 2: 0.5}, "L7": (l7 or {}).get(2, NO_CLASSES)}))
    return rows


def test_l5_splits_off_what_the_edges_tell_apart_and_names_the_rest():
    same = {c: [features(0.5)] * 10 for c in (0, 1, 2)}  # no threshold rule can split
    node = _separate((0, 1, 2), "", same, {0: [0], 1: [1], 2: [2]}, scored_set(), 0.05)
    assert node.kind == "compare" and node.rule == "L5"
    assert [c.attitudes for c in node.children] == [(0,), (1, 2)]
    assert node.children[0].kind == "leaf" and node.children[1].kind == "ambiguous"
    assert "S2, S3" in node.children[1].reason and "beyond the scope" in node.children[1].reason
    assert np.isclose(node.margin, 0.4)  # own side's best less the other's: median of 0.55, 0.3 and 0.4


def test_l7_separates_what_l5_leaves_when_the_surface_classes_place_the_edges():
    same = {c: [features(0.5)] * 10 for c in (0, 1, 2)}
    l7 = {0: {0: 0.7, 1: 0.3, 2: 0.3}, 1: {0: 0.2, 1: 0.6, 2: 0.3}, 2: {0: 0.2, 1: 0.3, 2: 0.6}}
    node = _separate((0, 1, 2), "", same, {0: [0], 1: [1], 2: [2]}, scored_set(l7=l7), 0.05)
    assert node.kind == "compare" and node.rule == "L5"  # L5 first, where it separates
    inner = node.children[1]
    assert inner.kind == "compare" and inner.rule == "L7" and [c.attitudes for c in inner.children] == [(1,), (2,)]
    assert np.isclose(inner.margin, 0.3)
    # where L7 has no classes to place, the rest stays ambiguous, with both rules' reach
    left = _separate((1, 2), "", same, {1: [1], 2: [2]}, scored_set(), 0.05)
    assert left.kind == "ambiguous" and "L5 right in" in left.reason and "L7 right in" in left.reason


def test_a_threshold_rule_that_separates_comes_before_l5():
    feats = {0: [features(0.5 + 0.001 * i) for i in range(10)], 1: [features(0.1 + 0.001 * i) for i in range(10)],
             2: [features(0.9 + 0.001 * i) for i in range(10)]}
    node = _separate((0, 1, 2), "", feats, {0: [0], 1: [1], 2: [2]}, scored_set(), 0.05)
    # the elongation separates all three by itself: a threshold split comes first
    assert node.kind == "split" and node.rule == "L1" and node.component == 1


def test_best_group_needs_a_decisive_margin_and_every_score():
    assert best_group({1: 0.6, 2: 0.3, 3: 0.55}, [[1], [2, 3]]) is None
    assert best_group({1: 0.7, 2: 0.3, 3: 0.55}, [[1], [2, 3]]) == 0
    assert best_group({1: 0.7, 2: float("nan"), 3: 0.1}, [[1], [2, 3]]) is None
    assert best_attitude({4: 0.2, 7: 0.9}) == 7 and best_attitude({4: 0.2}) is None
