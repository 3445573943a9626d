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
