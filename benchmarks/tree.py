"""Tree-compiler benchmark: the interpretation tree of every built-in part under the default
rig: shape groups, representative attitudes, tree depth, rules adopted, attitudes no rule
separates, the measured attitude error of the direction and rotation rules, and compile time.

Usage::

    python benchmarks/tree.py [--parts NAME ...] [--figures DIR]

Writes ``benchmarks/results/tree.json`` and ``benchmarks/results/tree.md`` with the machine
named; ``--figures`` also writes, per part, the paper's Fig. 1c (apparent shapes), 1d (shape
groups on the dome) and 1f (representative attitudes).
"""

import argparse
import logging
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scenes.files import atomic_write_bytes  # noqa: E402
from scenes.library import builtin_names, load_part  # noqa: E402
from scenes.recipe import RigSpec  # noqa: E402

from benchmarks.machine import machine, write_results  # noqa: E402


def run(names, figures):
    from sim.preview import encode_png
    from tree.apparent import Sensor, Viewer, apparent_shapes
    from tree.compile import compile_tree
    from tree.dome import dodecahedral_dome
    from tree.figures import apparent_shapes_sheet, dome_sheet, representatives_sheet, tree_sheet
    from tree.groups import shape_groups

    sensor = Sensor.from_rig(RigSpec())
    dome = dodecahedral_dome()
    rows = []
    for name in names:
        part = load_part(name)
        load_part(name)  # warm: the part's own caches are not the compiler's time
        t0 = time.perf_counter()
        tree = compile_tree(part, sensor)
        seconds = time.perf_counter() - t0
        st = tree.stats
        det = [a.determination for a in tree.attitudes]
        rows.append({
            "part": name, "symmetry": part.symmetry.label, "faces": len(part.faces), "groups": st["shape_groups"], "attitudes": st["attitudes"],
            "without": {str(g["index"] + 1): g["reason"] for g in tree.groups if g["representative"] is None},
            "depth": st["depth"], "rules": st["rules_adopted"], "classes": st["classes"], "twins": st["twins"],
            "splits": sum(1 for n in tree.root.nodes() if n.kind == "split"),
            "ambiguous": st["ambiguous"], "seconds": seconds,
            "attitude_error_deg": {str(a.group + 1): a.determination["error_deg_median"] for a in tree.attitudes},
            "attitude_half_turns": {str(a.group + 1): a.determination["half_turns"] for a in tree.attitudes},
            "attitude_error_up_to_half_turn_deg": {str(a.group + 1): a.determination["error_deg_median_up_to_half_turn"]
                                                   for a in tree.attitudes},
            "half_turn_open": [a.group + 1 for a in tree.attitudes if a.determination["half_turn_open"]],
            "attitudes_within_5_deg_up_to_half_turn": sum(
                1 for d in det if d["error_deg_median_up_to_half_turn"] is not None
                and d["error_deg_median_up_to_half_turn"] <= 5.0),
            "attitudes_within_5_deg": sum(1 for d in det if d["error_deg_median"] is not None
                                          and d["error_deg_median"] <= 5.0),
            "a6": {str(a.group + 1): a.determination["A6"] for a in tree.attitudes},
            "brothers": {str(a.group + 1): a.determination["brothers"] for a in tree.attitudes},
            "choice": {str(a.group + 1): a.determination["choice"] for a in tree.attitudes},
            "a2": {str(a.group + 1): a.determination["A2"] for a in tree.attitudes},
            "a5": {str(a.group + 1): a.determination["A5"] for a in tree.attitudes},
            "l5": [{"kind": n.kind, "attitudes": [a + 1 for a in n.attitudes], "reason": n.reason}
                   for n in tree.root.nodes() if n.kind in ("compare", "ambiguous")],
        })
        logging.info("%s: %s", name, rows[-1])
        if figures:
            viewer = Viewer(part, sensor)
            views = [viewer.view(d) for d in dome.centres]
            groups = shape_groups(part, apparent_shapes(part, sensor, dome.centres, viewer=viewer), viewer)
            out = Path(figures)
            out.mkdir(parents=True, exist_ok=True)
            for suffix, picture in (("fig1c-apparent-shapes", apparent_shapes_sheet(views, groups)),
                                    ("fig1d-shape-groups", dome_sheet(dome, groups)),
                                    ("fig1f-representatives", representatives_sheet(viewer, groups)),
                                    ("fig2-tree", tree_sheet(tree.root, attitudes=tree.attitudes))):
                atomic_write_bytes(out / f"{name}-{suffix}.png", encode_png(picture))
    return rows


def report(res):
    m = res["machine"]
    lines = ["# Tree compiler benchmark", "",
             f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, mitsuba {m['mitsuba']}, {m['system']}.",
             "Default rig (three lights 40 deg from the camera axis, 120 deg apart), the sensor's pixel (0.56 mm) "
             "at 0.85 m; 60 dome directions, attitude ranges on the 240-direction dome, 24 noisy observations per "
             "attitude; compile time from the part loaded to the tree built (no cache).", "",
             "| part | symmetry | CAD faces | shape groups | attitudes | groups without one | classes (twins by "
             "symmetry) | depth | splits | rules adopted | not separable | attitudes with error <= 5 deg (the rules "
             "adopted, median per attitude); up to a half turn | choice among the candidates | compile s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        why = "; ".join(f"S{k}: {v}" for k, v in r["without"].items()) or "-"
        amb = "; ".join(" ".join(f"S{a + 1}" for a in g) for g in r["ambiguous"]) or "-"
        twins = "; ".join(" ".join(f"S{a + 1}" for a in t) for t in r["twins"])
        lines.append(f"| {r['part']} | {r['symmetry']} | {r['faces']} | {r['groups']} | {r['attitudes']} | {why} | "
                     f"{r['classes']}{f' ({twins})' if twins else ''} | {r['depth']} | "
                     f"{r['splits']} | {', '.join(r['rules']) or '-'} | {amb} | {r['attitudes_within_5_deg']} of "
                     f"{r['attitudes']}; {r['attitudes_within_5_deg_up_to_half_turn']} | "
                     f"{'; '.join(f'S{k} {v}' for k, v in r['choice'].items() if v) or '-'} | {r['seconds']:.1f} |")
    lines += ["", "Attitudes whose region is symmetric about its centre, so that the region alone gives the "
              "rotation only up to a half turn: " + "; ".join(
                  f"{r['part']}: " + (" ".join(f"S{a}" for a in r["half_turn_open"]) or "none") for r in res["rows"]) + ".",
              "", "Median attitude error per attitude with the rules adopted (A1+A4+A3, and the choice among the "
              "candidates where one was adopted), "
              "degrees (a value near 180 is a half turn about the face's normal that the rules did not settle), "
              "and in brackets up to that half turn:", ""]
    for r in res["rows"]:
        up = r["attitude_error_up_to_half_turn_deg"]
        lines.append(f"- {r['part']}: " + ", ".join(
            (f"S{k} {v:.1f} ({up[k]:.1f})" if v is not None else f"S{k} -") for k, v in r["attitude_error_deg"].items()))
    lines += ["", "The choice among the candidates, per attitude where it could search (enough half-turn "
              "edges): share of the observations the edges (A6) got right (within 5 deg of the best candidate, over "
              "the observations where a candidate was within 5 deg of the truth) on the fitting half / the checking "
              "half, against A1+A4+A3 alone, and A6's margin (median support of the right candidate less the best "
              "rival); the same shares for the brother regions (A3), the brothers then the edges, A2 (the normals) "
              "then the edges, and A5 (the surface classes' positions) then the edges. A way is "
              "acceptable where it beats A1+A4+A3 on the fitting half, does no worse on the checking half, and its "
              "median error is no larger on either; the acceptable one right most often is adopted:", ""]
    for r in res["rows"]:
        def pct(x):
            return "-" if x is None else f"{x:.0%}"

        cells = [f"S{k} {pct(v['rate_fit'])}/{pct(v['rate_check'])} vs {pct(v['a3_rate_fit'])}/"
                 f"{pct(v['a3_rate_check'])}, {v['margin']:+.2f}; brothers {pct(b['rate_fit'])}/{pct(b['rate_check'])},"
                 f" then edges {pct(b['with_edges']['rate_fit'])}/{pct(b['with_edges']['rate_check'])};"
                 f" A2 then edges {pct(r['a2'][k]['rate_fit'])}/{pct(r['a2'][k]['rate_check'])};"
                 f" A5 then edges {pct(r['a5'][k]['rate_fit'])}/{pct(r['a5'][k]['rate_check'])}"
                 f"{' (' + r['choice'][k] + ' adopted)' if r['choice'][k] else ''}"
                 for k, v in r["a6"].items() if v.get("margin") is not None for b in [r["brothers"][k]]]
        lines.append(f"- {r['part']}: " + ("; ".join(cells) or "nowhere"))
    lines += ["", "The edge rule L5 on each set of attitudes no threshold separates (adopted as a compare node "
              "when the edges pick the right attitude in at least 80% of both halves of the observations):", ""]
    for r in res["rows"]:
        lines.append(f"- {r['part']}: " + ("; ".join(
            f"{' '.join(f'S{a}' for a in n['attitudes'])}: {'adopted' if n['kind'] == 'compare' else 'not adopted'}"
            f" ({n['reason'].split('; ')[-1]})" for n in r.get("l5", [])) or "no such set"))
    lines += ["", "Target (issue 5): compile time <= 60 s per part."]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=list(builtin_names()))
    ap.add_argument("--figures", default=None)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rows = run(args.parts, args.figures)
    res = {"machine": machine("mitsuba"), "rows": rows}
    write_results(args.out, "tree", res, report)


if __name__ == "__main__":
    main()
