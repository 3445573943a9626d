"""The edge rules' adoption, measured on the compiler's noisy observations.

- A6, per representative attitude (:func:`determination_rules`): the direction and rotation
  from A1 + A4 + A3 (:func:`vision.interpretation.interpretations`, first candidate), and the
  edge rule's choice among all the candidates (:func:`vision.interpretation.choose`). A choice
  is right when its error is within ``RIGHT_DEG`` of the best candidate's, counted over the
  observations where some candidate is within ``RIGHT_DEG`` of the truth. A6 is adopted for an
  attitude when it is right more often than A1 + A4 + A3 on the first half of the
  observations (at least ``A6_MIN_COUNTED`` of them with a right candidate) and no less often
  on the second, and its median error is no larger on either half. Its margin is the median over the
  observations of the right candidate's support less the best rival's.
- L5, per set of attitudes no threshold rule separates (:func:`adopt_l5`): the set is split in
  two sides, each observation going to the side whose attitudes' edges explain it best
  (:func:`vision.interpretation.attitude_scores`, :func:`vision.interpretation.best_group`).
  The split that sends the most observations right (the smaller share of the two halves,
  alternate observations) is adopted as a ``compare`` node when that share is at least
  ``L5_MIN_ACCURACY``; each side is split again (a threshold rule first, if one now
  separates it). What nothing separates stays ambiguous, its reason saying what L5 reached.
"""

import numpy as np

from tree.rules import RULE_NAMES, Node, best_split
from vision.attitude import SKEW_MIN, rotation_angle_deg
from vision.interpretation import attitude_scores, best_group, choose, interpretations, rivals

RIGHT_DEG = 5.0  # a choice is right when within this of the best candidate's error
A6_MIN_COUNTED = 3  # observations with a right candidate that a half needs for its rate
L5_MIN_ACCURACY = 0.8  # L5 is adopted when right this often on both halves of the observations


def _errors(candidates, R, rotations):
    """Degrees from each candidate's attitude to the truth ``R``, up to the part's symmetries."""
    return [min(rotation_angle_deg(c.R_cam_obj, R @ S) for S in rotations) for c in candidates]


def determination_rules(regions, target, obs, truths, symmetry):
    """The attitude determination of one representative attitude, measured on the observations:
    A1 + A4 + A3, and A6 where it is adopted; errors in degrees, up to the part's symmetries (and
    up to a half turn about the target face's normal: the ambiguity a region symmetric about
    its centre leaves)."""
    rotations = symmetry.rotations()
    rows = []  # per observation: errors of A1+A4+A3, of A6, up to a half turn; A6's margin; the best
    for o, R in zip(obs, truths):
        t = o.target
        candidates = interpretations(t, regions)
        if not candidates:
            continue
        errors = _errors(candidates, R, rotations)
        choice = choose(*o.edges(), t, candidates)
        s = np.array(choice.supports)
        right = int(np.argmin(errors))  # the best a choice among the candidates can do
        others = s[rivals(candidates, right)]
        margin = s[right] - np.nanmax(others) if np.isfinite(s[right]) and np.isfinite(others).any() else np.nan
        rows.append((errors[0], errors[choice.index], min(errors[:2]), margin, min(errors)))
    d = np.asarray(target.shape)
    symmetric = bool(abs(target.skew) <= SKEW_MIN
                     and np.linalg.norm(np.roll(d, len(d) // 2) - d) <= 0.1 * np.linalg.norm(d))
    out = {"model_regions": len(regions), "model_skew": target.skew, "half_turn_open": symmetric,
           "model_half_turn_edges": [int(np.median([len(x) for x in r.edges.dists])) if r.edges.dists else 0
                                     for r in regions], "observations": len(rows)}
    if not rows:
        return {**out, "rules": ["A1", "A4", "A3"], "A6": {"adopted": False, "reason": "no observation"},
                "error_deg_median": None, "error_deg_p90": None, "error_deg_median_up_to_half_turn": None,
                "half_turns": 0, "half_turn_settled": False}
    a = np.array(rows)
    fit, check = slice(0, (len(a) + 1) // 2), slice((len(a) + 1) // 2, None)

    def rate(col, part):  # share of the observations with a right candidate that came out right
        x = a[part]
        x = x[x[:, 4] <= RIGHT_DEG]
        return float(np.mean(x[:, col] <= x[:, 4] + RIGHT_DEG)) if len(x) >= A6_MIN_COUNTED else None

    def no_worse(part):  # A6's median error no larger than A1 + A4 + A3's
        x = a[part]
        return not len(x) or bool(np.median(x[:, 1]) <= np.median(x[:, 0]) + 1e-9)

    a3_fit, a6_fit, a3_check, a6_check = rate(0, fit), rate(1, fit), rate(0, check), rate(1, check)
    margins = a[:, 3][np.isfinite(a[:, 3])]
    enough = len(margins) > 0 and a6_fit is not None
    adopted = bool(enough and a6_fit > a3_fit and (a6_check is None or a6_check >= a3_check)
                   and no_worse(fit) and no_worse(check))

    def pct(x):
        return "-" if x is None else f"{x:.0%}"

    said = (f"right in {pct(a6_fit)} / {pct(a6_check)} of the fitting / checking observations, A1 + A4 + A3 alone "
            f"{pct(a3_fit)} / {pct(a3_check)}")
    a6 = {"adopted": adopted, "rate_fit": a6_fit, "rate_check": a6_check, "a3_rate_fit": a3_fit,
          "a3_rate_check": a3_check, "margin": float(np.median(margins)) if len(margins) else None,
          "reason": ("too few half-turn edges, or observations with a right candidate, to measure it" if not enough else
                     f"adopted: {said}" if adopted else f"not adopted: {said}")}
    e = a[:, 1] if adopted else a[:, 0]
    half_turns = int(np.sum(e > 150.0))
    return {**out, "rules": ["A1", "A4", "A3"] + (["A6"] if adopted else []), "A6": a6,
            "error_deg_median": float(np.median(e)), "error_deg_p90": float(np.percentile(e, 90)),
            "error_deg_median_up_to_half_turn": float(np.median(a[:, 2])), "half_turns": half_turns,
            "half_turn_settled": half_turns * 4 <= len(e)}


def adopt_l5(root, classes, members, regions, observed, *, min_margin=0.05):
    """``root`` with each ambiguous leaf that the edges separate (in part) replaced by L5
    ``compare`` nodes (module docstring).

    An ambiguous set is split in two by the edges where some split of it sends at least
    ``L5_MIN_ACCURACY`` of both halves of its observations to the right side (the best such
    split first); each side is then split again, by a threshold rule
    (:mod:`tree.rules`, at least ``min_margin``) if one separates it now, else by the edges,
    until every attitude is alone or nothing separates what is left.

    Parameters
    ----------
    root : tree.rules.Node
    classes : dict of int -> list of dict
        Per class, the features of its observations (as :func:`tree.rules.build_classification`).
    members : dict of int -> list of int
        The attitudes of each class (symmetric twins share one).
    regions : dict of int -> list of vision.interpretation.WorkRegion
        Each attitude's work regions.
    observed : dict of int -> (list of tree.observe.Observation, list of (3, 3) R_cam_obj)
        Each attitude's noisy observations and their true attitudes.
    """
    if root.kind == "split":
        return Node(root.kind, root.attitudes, root.rule, root.component, root.threshold, root.margin,
                    tuple(adopt_l5(c, classes, members, regions, observed, min_margin=min_margin)
                          for c in root.children), root.reason)
    if root.kind != "ambiguous":
        return root
    ids = root.attitudes
    by_attitude = {a: regions[a] for c in ids for a in members[c]}
    scored = []  # (class, half, scores of every attitude of the set)
    for c in ids:
        for a in members[c]:
            for i, o in enumerate(observed[a][0]):
                scored.append((c, i % 2, attitude_scores(*o.edges(), o.target, by_attitude)))
    return _separate(tuple(ids), root.reason, classes, members, scored, min_margin)


def _l5_split(ids, members, scored):
    """``(accuracy, lower, upper, margin)`` of the best split of the classes ``ids`` in two by
    the edges, or None: accuracy the smaller of the two halves' shares routed right."""
    best = None
    first, rest = ids[0], ids[1:]
    for mask in range(2 ** len(rest)):
        side_a = (first,) + tuple(c for k, c in enumerate(rest) if mask >> k & 1)
        side_b = tuple(c for c in ids if c not in side_a)
        if not side_b:
            continue
        groups = [[a for c in side_a for a in members[c]], [a for c in side_b for a in members[c]]]
        right, margins = {0: [], 1: []}, []
        for c, half, scores in scored:
            if c not in ids:
                continue
            mine = 0 if c in side_a else 1
            right[half].append(best_group(scores, groups) == mine)
            own, other = (max(scores[a] for a in groups[g]) for g in (mine, 1 - mine))
            if np.isfinite(own) and np.isfinite(other):
                margins.append(own - other)
        acc = min(float(np.mean(right[h])) if right[h] else 0.0 for h in (0, 1))
        key = (acc, -abs(len(side_a) - len(side_b)))
        if best is None or key > best[0]:
            best = (key, side_a, side_b, float(np.median(margins)) if margins else float("nan"))
    if best is None:
        return None
    (acc, _), side_a, side_b, margin = best
    return acc, tuple(sorted(side_a)), tuple(sorted(side_b)), margin


def _separate(ids, reason, classes, members, scored, min_margin):
    """The node that separates the classes ``ids``: a leaf, a threshold split, an L5 compare
    node, or an ambiguous leaf (``reason``: why the threshold rules could not)."""
    if len(ids) == 1:
        return Node("leaf", ids)
    split = best_split(ids, classes, tuple(RULE_NAMES))
    if split is not None and split[0] >= min_margin:
        margin, rule, k, threshold, lower, upper = split
        return Node("split", ids, rule, k, threshold, margin,
                    tuple(_separate(side, reason, classes, members, scored, min_margin) for side in (lower, upper)))
    l5 = _l5_split(ids, members, scored)
    names = ", ".join(f"S{a + 1}" for a in ids)
    if l5 is not None and l5[0] >= L5_MIN_ACCURACY:
        acc, lower, upper, margin = l5
        said = (f"L5 (edges) sends {acc:.0%} of each half of the observations to the right side "
                f"({' '.join(f'S{a + 1}' for a in lower)} | {' '.join(f'S{a + 1}' for a in upper)})")
        return Node("compare", ids, "L5", -1, float("nan"), margin,
                    tuple(_separate(side, reason, classes, members, scored, min_margin) for side in (lower, upper)),
                    said)
    best = "no split" if l5 is None else f"at best {l5[0]:.0%} of a half"
    why = (split and f"the best threshold split ({split[1]}[{split[2]}]) has margin {split[0]:.3f}, under "
           f"{min_margin}") or "no feature varies between them"
    return Node("ambiguous", ids, margin=float("nan") if split is None else split[0],
                reason=f"no rule separates {names}: {why}; L5 (edges) right in {best}, under "
                       f"{L5_MIN_ACCURACY:.0%} (beyond the scope of the method)")
