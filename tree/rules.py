"""Rule adoption, measured: the classification part of the interpretation tree.

The paper leaves to a person whether a rule (L1 face inertia, L2 face shape, L3 EGI, L4 surface
characteristics, L6 region distribution) can split a set of representative attitudes. (L5,
the edge distribution, and L7, the edges relative to the surface characteristics, are tried
on the sets these leave ambiguous: :mod:`tree.edge_rules`.)
Here it is decided from the noisy synthetic
observations of every attitude (:mod:`tree.observe`), each observation at its own direction
within the attitude's range, rotation about the view, and noise.

A rule's feature is a vector (:func:`vision.features.region_description`); a node tests one of
its components against a threshold, like the paper's "from the inertia value (L1)". For every
rule, component, and cut between the candidates sorted by their median value, the split's
*gap* is between the two sides' observations, ``P10(upper) - P90(lower)``, over their whole
range, ``P90(upper) - P10(lower)`` (so up to a tenth of a side's observations may stray
without closing it): positive means the sides are apart under the bench's noise. The
observations are halved: one half orders the candidates and sets the threshold (the middle
of its gap), the other checks it, and the *margin* is the smallest of the two gaps and the
threshold's depth inside the checking half's gap. The split with the largest margin is
adopted (most decisive first), and both sides are split again until every attitude is alone. A set no
split separates with a margin of at least ``min_margin`` becomes an *ambiguous* leaf naming its
attitudes and the best margin found: the paper's "beyond the scope" case.
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError

RULE_NAMES = {"L1": "original face inertia", "L2": "original face shape d(theta)", "L3": "extended Gaussian image",
              "L4": "surface characteristic distribution", "L6": "region distribution (brother regions)"}


@dataclass(frozen=True, eq=False)
class Node:
    """One node of the classification part.

    Attributes
    ----------
    kind : str
        ``split`` (a threshold on one feature component sends an observation to one of two
        children), ``compare`` (rule L5 or L7: an observation goes to the one of its two children,
        each a subtree over a side of the attitudes, whose attitudes' edges explain it best by
        ``decisive``, :func:`vision.interpretation.best_group`; set by
        :func:`tree.edge_rules.adopt_l5`), ``leaf`` (one attitude) or ``ambiguous``
        (attitudes no rule separates).
    attitudes : tuple of int
        The representative attitudes (shape group indices) still possible here.
    rule : str
        A split's rule ("" otherwise).
    component : int
        Which component of the rule's feature vector a split tests.
    threshold : float
        Below it: the first child; at or above: the second.
    margin : float
        A split's margin (module docstring); a compare node's median, over the observations,
        of the best edge support on their own side less the best on the other side; for an
        ambiguous leaf the best margin any split reached.
    children : tuple of Node
        A split's two children.
    reason : str
        Why a leaf is ambiguous; what a compare node measured.
    """

    kind: str
    attitudes: tuple
    rule: str = ""
    component: int = -1
    threshold: float = float("nan")
    margin: float = float("nan")
    children: tuple = ()
    reason: str = ""

    def route(self, features):
        """The child an observation's ``features`` (dict rule -> vector) goes to."""
        if self.kind != "split":
            raise InputError(f"node of kind {self.kind!r}: only a split routes")
        x = float(np.asarray(features[self.rule], dtype=np.float64)[self.component])
        return self.children[0] if x < self.threshold else self.children[1]

    def depth(self):
        return 1 + max((c.depth() for c in self.children), default=0)

    def nodes(self):
        yield self
        for c in self.children:
            yield from c.nodes()


def _gap(lo, hi):
    """``(margin, threshold)`` of two sides' values (module docstring)."""
    top, bottom = np.percentile(lo, 90), np.percentile(hi, 10)
    span = np.percentile(hi, 90) - np.percentile(lo, 10)
    if not span > 0:
        return float("nan"), float("nan")
    return float((bottom - top) / span), float((top + bottom) / 2)


def best_split(attitudes, samples, rules):
    """``(margin, rule, component, threshold, lower, upper)`` of the best split, or None.

    The observations alternate between a fitting half (the order of the candidates and the
    threshold) and a checking half; a split's margin is the smaller of the two halves' gaps,
    and no larger than how far the fitted threshold lies inside the checking half's gap."""
    best = None
    for rule in rules:
        data = {a: np.array([s[rule] for s in samples[a]], dtype=np.float64) for a in attitudes}
        fit = {a: data[a][0::2] for a in attitudes}
        check = {a: data[a][1::2] if len(data[a]) > 1 else data[a] for a in attitudes}
        dims = data[attitudes[0]].shape[1]
        for k in range(dims):
            med = sorted(attitudes, key=lambda a: (float(np.median(fit[a][:, k])), a))
            for cut in range(1, len(med)):
                lower, upper = med[:cut], med[cut:]
                m_fit, threshold = _gap(np.concatenate([fit[a][:, k] for a in lower]),
                                        np.concatenate([fit[a][:, k] for a in upper]))
                lo = np.concatenate([check[a][:, k] for a in lower])
                hi = np.concatenate([check[a][:, k] for a in upper])
                m_check, _ = _gap(lo, hi)
                if np.isnan(m_fit) or np.isnan(m_check):
                    continue
                span = np.percentile(hi, 90) - np.percentile(lo, 10)
                inside = min(threshold - np.percentile(lo, 90), np.percentile(hi, 10) - threshold) / span * 2
                margin = min(m_fit, m_check, inside)
                key = (margin, -abs(len(lower) - len(upper)))  # ties: the more even split
                if best is None or key > best[0]:
                    best = (key, rule, k, threshold, tuple(sorted(lower)), tuple(sorted(upper)))
    if best is None:
        return None
    (margin, _), rule, k, threshold, lower, upper = best
    return margin, rule, k, threshold, lower, upper


def build_classification(samples, *, rules=tuple(RULE_NAMES), min_margin=0.05):
    """The classification part of the tree.

    Parameters
    ----------
    samples : dict of int -> list of dict
        Per representative attitude, the features (rule -> vector) of its noisy observations.
    rules : sequence of str
        The rules that may be adopted.
    min_margin : float
        The least margin for a split to be adopted.

    Returns
    -------
    Node
    """
    attitudes = tuple(sorted(samples))
    if not attitudes:
        raise InputError("samples: no representative attitude; expected at least one")
    for a in attitudes:
        if not samples[a]:
            raise InputError(f"samples: attitude {a} has no observation; expected at least one")
    return _build(attitudes, samples, tuple(rules), min_margin)


def _build(attitudes, samples, rules, min_margin):
    if len(attitudes) == 1:
        return Node("leaf", attitudes)
    split = best_split(attitudes, samples, rules)
    if split is None or split[0] < min_margin:
        names = ", ".join(f"S{a + 1}" for a in attitudes)
        found = "no feature varies between them" if split is None else \
            f"the best split ({split[1]}[{split[2]}]) has margin {split[0]:.3f}, under {min_margin}"
        return Node("ambiguous", attitudes, margin=float("nan") if split is None else split[0],
                    reason=f"no rule separates {names}: {found} (beyond the scope of the method)")
    margin, rule, k, threshold, lower, upper = split
    return Node("split", attitudes, rule, k, threshold, margin,
                (_build(lower, samples, rules, min_margin), _build(upper, samples, rules, min_margin)))
