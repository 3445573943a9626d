"""The choice among a region's candidate attitudes, and the edge rule L5, measured on the
compiler's noisy observations.

Per representative attitude (:func:`determination_rules`), A1 + A4 + A3 give the first
candidate (:func:`vision.interpretation.interpretations`). The others are its other end, the
next d(theta) shifts, the work regions that look alike, and for a cylindrical region turns
about its axis (A7). Five ways to choose among them are measured:

- A6, the edges (:func:`vision.interpretation.choose`);
- A3 on the brother regions: whether the other regions seen lie where the candidate puts the
  work model's other regions (:func:`vision.interpretation.choose_by_brothers`);
- the brothers, then the edges among the candidates they leave;
- A2, the observed normals turned into the object frame against the work region's
  (:func:`vision.interpretation.needle_misfit`), then the edges;
- A5, the surface classes' mean points against where the candidate puts the work region's
  (:func:`vision.interpretation.class_misfit`), then the edges.

A choice is right when its error is within ``RIGHT_DEG`` of the best candidate's, counted over
the observations where some candidate is that close to the truth. A way is acceptable when
it is right more often than A1 + A4 + A3 on the first half of the observations and no less
often on the second (each half with at least ``A6_MIN_COUNTED`` observations that have a
right candidate), and its median error is no larger on either half. The acceptable way right
most often is adopted (``choice``). ``error_deg_median`` is over all the observations,
``error_deg_median_check`` over the checking half only (the half that did not choose). A6's
margin is the median over the observations of the right candidate's support less the best
rival's.

L5, per set of attitudes no threshold rule separates (:func:`adopt_l5`), splits the set in two
sides, each observation going to the side whose attitudes' edges explain it best
(:func:`vision.interpretation.attitude_scores`, :func:`vision.interpretation.best_group`).
The split that sends the most of the fitting half of the observations right (alternate
observations) becomes a ``compare`` node when that share, and the share of the checking
half, are at least ``L5_MIN_ACCURACY``. Each side is split again, by a threshold rule first if
one now separates it. Where L5 finds no such split, L7 is tried the same way: each attitude
scored by the edges of only those of its candidates that put the work region's surface
classes where they are seen (the paper's "relationship between a particular edge and a
particular surface characteristic distribution"; it says nothing about a region with fewer
than two surface classes). What nothing separates stays ambiguous, its reason saying what L5
and L7 reached.
"""

import numpy as np

from tree.rules import RULE_NAMES, Node, best_split
from vision.attitude import SKEW_MIN, rotation_angle_deg
from vision.interpretation import (attitude_scores, best_group, choose, choose_by_brothers, determine,
                                   interpretations, rivals)

RIGHT_DEG = 5.0  # a choice is right when within this of the best candidate's error
A6_MIN_COUNTED = 3  # observations with a right candidate that a half needs for its rate
L5_MIN_ACCURACY = 0.8  # L5 (or L7) is adopted when right this often on both halves of the observations
EDGE_RULES = {"L5": "edges", "L7": "edges placed by the surface classes"}  # tried in this order


def _errors(candidates, R, rotations):
    """Degrees from each candidate's attitude to the truth ``R``, up to the part's symmetries."""
    return [min(rotation_angle_deg(c.R_cam_obj, R @ S) for S in rotations) for c in candidates]


CHOICES = {"A6": 1, "brothers": 5, "brothers+A6": 6, "A2+A6": 7, "A5+A6": 8}  # ways to choose: their rows' column
RULES_USED = {"A6": 1, "brothers": 1, "brothers+A6": 2, "A2+A6": 2, "A5+A6": 2}
UP_TO_HALF = 9  # rows' column of the first up-to-a-half-turn error (A1+A4+A3's), then one per way


def determination_rules(regions, target, obs, truths, symmetry):
    """The attitude determination of one representative attitude, measured on the observations:
    A1 + A4 + A3, and the best adopted way to choose among the other candidates (``choice``,
    one of ``CHOICES``; module docstring); errors in degrees, up to the part's symmetries (and up to a half turn
    about the target face's normal: the ambiguity a region symmetric about its centre leaves)."""
    rotations = symmetry.rotations()
    # per observation: errors of A1+A4+A3 (0), of A6 (1); A1+A4+A3's up to a half turn (2); A6's
    # margin (3); the best candidate's error (4); errors of the other ways (CHOICES: 5-8); then
    # from UP_TO_HALF, each way's error up to a half turn (A1+A4+A3 first, then CHOICES' order)
    rows = []
    for o, R in zip(obs, truths):
        t = o.target
        candidates = interpretations(t, regions)
        if not candidates:
            continue
        errors = _errors(candidates, R, rotations)
        edges = o.edges()
        choice = choose(*edges, t, candidates)
        s = np.array(choice.supports)
        right = int(np.argmin(errors))  # the best a choice among the candidates can do
        others = s[rivals(candidates, right)]
        margin = s[right] - np.nanmax(others) if np.isfinite(s[right]) and np.isfinite(others).any() else np.nan
        kept, _ = choose_by_brothers(o.parts[1:], t, candidates, regions)
        # the recognizer's own choice (vision.interpretation.determine), on this one edge search
        both, a2, a5 = (determine(way, candidates, edges, t, o.parts[1:], regions, choice=choice)[0]
                        for way in ("brothers+A6", "A2+A6", "A5+A6"))
        picks = (0, choice.index, kept[0], both, a2, a5)

        def up_to_half_turn(k):  # the candidates come in pairs, the two ends of one axis
            return min(errors[k], errors[k ^ 1]) if (k ^ 1) < len(errors) else errors[k]

        rows.append((errors[0], errors[choice.index], min(errors[:2]), margin, min(errors), errors[kept[0]],
                     errors[both], errors[a2], errors[a5]) + tuple(up_to_half_turn(k) for k in picks))
    d = np.asarray(target.shape)
    symmetric = bool(abs(target.skew) <= SKEW_MIN
                     and np.linalg.norm(np.roll(d, len(d) // 2) - d) <= 0.1 * np.linalg.norm(d))
    out = {"model_regions": len(regions), "model_skew": target.skew, "half_turn_open": symmetric,
           "model_half_turn_edges": [int(np.median([len(x) for x in r.edges.dists])) if r.edges.dists else 0
                                     for r in regions], "observations": len(rows)}
    if not rows:
        none = {"adopted": False, "rate_fit": None, "rate_check": None}
        return {**out, "rules": ["A1", "A4", "A3"], "choice": None,
                "A6": {**none, "a3_rate_fit": None, "a3_rate_check": None, "margin": None, "reason": "no observation"},
                "brothers": {**none, "with_edges": {"rate_fit": None, "rate_check": None}}, "A2": none, "A5": none,
                "error_deg_median": None, "error_deg_median_check": None, "error_deg_p90": None,
                "error_deg_median_up_to_half_turn": None, "half_turns": 0, "half_turn_settled": False}
    a = np.array(rows)
    fit, check = slice(0, (len(a) + 1) // 2), slice((len(a) + 1) // 2, None)

    def rate(col, part):  # share of the observations with a right candidate that came out right
        x = a[part]
        x = x[x[:, 4] <= RIGHT_DEG]
        return float(np.mean(x[:, col] <= x[:, 4] + RIGHT_DEG)) if len(x) >= A6_MIN_COUNTED else None

    def no_worse(col, part):  # the choice's median error no larger than A1 + A4 + A3's
        x = a[part]
        return not len(x) or bool(np.median(x[:, col]) <= np.median(x[:, 0]) + 1e-9)

    def pct(x):
        return "-" if x is None else f"{x:.0%}"

    base_fit, base_check = rate(0, fit), rate(0, check)
    margins = a[:, 3][np.isfinite(a[:, 3])]
    measured = {}
    for name, col in CHOICES.items():
        f, c = rate(col, fit), rate(col, check)
        ok = bool(f is not None and c is not None and f > base_fit and c >= base_check and no_worse(col, fit)
                  and no_worse(col, check))
        measured[name] = {"adopted": False, "acceptable": ok, "rate_fit": f, "rate_check": c,
                          "said": f"right in {pct(f)} / {pct(c)} of the fitting / checking observations, "
                                  f"A1 + A4 + A3 alone {pct(base_fit)} / {pct(base_check)}"}
    ok = [n for n in CHOICES if measured[n]["acceptable"]]
    best = (max(ok, key=lambda n: (measured[n]["rate_fit"], measured[n]["rate_check"], -RULES_USED[n], -len(n)))
            if ok else None)  # ties: the fewer rules
    if best is not None:
        measured[best]["adopted"] = True
    enough = len(margins) > 0 and measured["A6"]["rate_fit"] is not None
    a6 = {"adopted": best in ("A6", "brothers+A6"), "rate_fit": measured["A6"]["rate_fit"],
          "rate_check": measured["A6"]["rate_check"], "a3_rate_fit": base_fit, "a3_rate_check": base_check,
          "margin": float(np.median(margins)) if len(margins) else None,
          "reason": ("too few half-turn edges, or observations with a right candidate, to measure it" if not enough
                     else ("adopted: " if best in ("A6", "brothers+A6") else
                           f"acceptable, but {best} does better: " if measured["A6"]["acceptable"] else
                           "not adopted: ") + measured["A6"]["said"])}
    others = {name[:2]: {"adopted": best == name, "rate_fit": measured[name]["rate_fit"],
                         "rate_check": measured[name]["rate_check"]} for name in ("A2+A6", "A5+A6")}
    brothers = {k: measured["brothers"][k] for k in ("rate_fit", "rate_check")}
    brothers.update({"adopted": best in ("brothers", "brothers+A6"),
                     "with_edges": {k: measured["brothers+A6"][k] for k in ("rate_fit", "rate_check")}})
    e = a[:, CHOICES[best]] if best else a[:, 0]
    e_half = a[:, UP_TO_HALF + list((None,) + tuple(CHOICES)).index(best)]
    half_turns = int(np.sum(e > 150.0))
    rules = ["A1", "A4", "A3"] + {None: [], "A6": ["A6"], "brothers": ["A3 brothers"],
                                  "brothers+A6": ["A3 brothers", "A6"], "A2+A6": ["A2", "A6"],
                                  "A5+A6": ["A5", "A6"]}[best]
    return {**out, "rules": rules, "choice": best, "A6": a6, "brothers": brothers, **others,
            "error_deg_median": float(np.median(e)),
            "error_deg_median_check": float(np.median(e[check])) if len(e[check]) else None,
            "error_deg_p90": float(np.percentile(e, 90)),
            "error_deg_median_up_to_half_turn": float(np.median(e_half)), "half_turns": half_turns,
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
                scored.append((c, i % 2, attitude_scores(*o.edges(), o.target, by_attitude, rule="both")))
    return _separate(tuple(ids), root.reason, classes, members, scored, min_margin)


L5_MAX_CLASSES = 12  # L5 tries every split of a set in two up to this many classes (2^11 splits)


def _l5_split(ids, members, scored, rule="L5"):
    """``(accuracy fit, accuracy check, lower, upper, margin)`` of the best split of the classes
    ``ids`` in two by the edges (``rule`` L5, or L7: the edges of the candidates that place the
    surface classes right), or None: the split is chosen on the fitting half of the
    observations (the share routed to the right side) and checked on the other."""
    if len(ids) > L5_MAX_CLASSES:
        return None
    best = None
    first, rest = ids[0], ids[1:]
    for mask in range(2 ** len(rest)):
        side_a = (first,) + tuple(c for k, c in enumerate(rest) if mask >> k & 1)
        side_b = tuple(c for c in ids if c not in side_a)
        if not side_b:
            continue
        groups = [[a for c in side_a for a in members[c]], [a for c in side_b for a in members[c]]]
        right, margins = {0: [], 1: []}, []
        for c, half, by_rule in scored:
            if c not in ids:
                continue
            scores = by_rule[rule]
            mine = 0 if c in side_a else 1
            right[half].append(best_group(scores, groups) == mine)
            own, other = (_best(scores[a] for a in groups[g]) for g in (mine, 1 - mine))
            if np.isfinite(own) and np.isfinite(other):
                margins.append(own - other)
        acc = [float(np.mean(right[h])) if right[h] else 0.0 for h in (0, 1)]
        key = (acc[0], -abs(len(side_a) - len(side_b)))
        if best is None or key > best[0]:
            best = (key, acc, side_a, side_b, float(np.median(margins)) if margins else float("nan"))
    if best is None:
        return None
    _, acc, side_a, side_b, margin = best
    return acc[0], acc[1], tuple(sorted(side_a)), tuple(sorted(side_b)), margin


def _best(values):
    """The largest of ``values``, NaN when none is finite."""
    v = np.array(list(values), dtype=np.float64)
    return float(np.nanmax(v)) if np.isfinite(v).any() else float("nan")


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
    tried = {rule: _l5_split(ids, members, scored, rule) for rule in EDGE_RULES}
    names = ", ".join(f"S{a + 1}" for a in ids)
    for rule, found in tried.items():
        if found is not None and min(found[:2]) >= L5_MIN_ACCURACY:
            acc_fit, acc_check, lower, upper, margin = found
            said = (f"{rule} ({EDGE_RULES[rule]}) sends {acc_fit:.0%} / {acc_check:.0%} of the fitting / checking "
                    f"observations to the right side ({' '.join(f'S{a + 1}' for a in lower)} | "
                    f"{' '.join(f'S{a + 1}' for a in upper)})")
            return Node("compare", ids, rule, -1, float("nan"), margin,
                        tuple(_separate(side, reason, classes, members, scored, min_margin)
                              for side in (lower, upper)), said)
    reached = "; ".join(f"{rule} right in " + ("no split tried" if found is None else
                        f"{found[0]:.0%} / {found[1]:.0%} of the fitting / checking observations at best")
                        for rule, found in tried.items())
    why = (split and f"the best threshold split ({split[1]}[{split[2]}]) has margin {split[0]:.3f}, under "
           f"{min_margin}") or "no feature varies between them"
    return Node("ambiguous", ids, margin=float("nan") if split is None else split[0],
                reason=f"no rule separates {names}: {why}; {reached}, under "
                       f"{L5_MIN_ACCURACY:.0%} (beyond the scope of the method)")
