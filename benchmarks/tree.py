"""Tree-compiler benchmark, first stage: shape groups and representative attitudes of every
built-in part under the default rig, and how long they take.

Usage::

    python benchmarks/tree.py [--parts NAME ...] [--figures DIR]

Writes ``benchmarks/results/tree.json`` and ``benchmarks/results/tree.md`` with the machine
named; ``--figures`` also writes, per part, the paper's Fig. 1c (apparent shapes), 1d (shape
groups on the dome) and 1f (representative attitudes).
"""

import argparse
import json
import logging
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scenes.files import atomic_write_bytes, atomic_write_text  # noqa: E402
from scenes.library import builtin_names, load_part  # noqa: E402
from scenes.recipe import RigSpec  # noqa: E402

from benchmarks.machine import machine  # noqa: E402


def run(names, figures):
    from sim.preview import encode_png
    from tree.apparent import Sensor, Viewer
    from tree.dome import dodecahedral_dome
    from tree.figures import apparent_shapes_sheet, dome_sheet, representatives_sheet
    from tree.groups import shape_groups

    sensor = Sensor.from_rig(RigSpec())
    dome = dodecahedral_dome()
    rows = []
    for name in names:
        part = load_part(name)
        t0 = time.perf_counter()
        viewer = Viewer(part, sensor)
        views = [viewer.view(d) for d in dome.centres]
        shapes = [viewer.apparent_shape(v) for v in views]
        t1 = time.perf_counter()
        groups = shape_groups(part, shapes, viewer)
        t2 = time.perf_counter()
        rows.append({
            "part": name, "faces": len(part.faces), "groups": len(groups),
            "attitudes": sum(g.representative is not None for g in groups),
            "without": {str(g.index + 1): g.reason for g in groups if g.representative is None},
            "group_sizes": [len(g.members) for g in groups],
            "apparent_shapes_s": t1 - t0, "groups_s": t2 - t1,
        })
        logging.info("%s: %s", name, rows[-1])
        if figures:
            out = Path(figures)
            out.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(out / f"{name}-fig1c-apparent-shapes.png", encode_png(apparent_shapes_sheet(views, groups)))
            atomic_write_bytes(out / f"{name}-fig1d-shape-groups.png", encode_png(dome_sheet(dome, groups)))
            atomic_write_bytes(out / f"{name}-fig1f-representatives.png",
                               encode_png(representatives_sheet(viewer, groups)))
    return rows


def report(res):
    m = res["machine"]
    lines = ["# Tree compiler benchmark: shape groups and representative attitudes", "",
             f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, mitsuba {m['mitsuba']}, {m['system']}.",
             "Default rig (three lights 40 deg from the camera axis, 120 deg apart); the 60 directions of the "
             "dodecahedral dome; the sensor's pixel (0.56 mm) on the part alone.", "",
             "| part | CAD faces | shape groups | representative attitudes | groups without one (why) | "
             "directions per group | apparent shapes s | groups s |", "|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        why = "; ".join(f"S{k}: {v}" for k, v in r["without"].items()) or "-"
        lines.append(f"| {r['part']} | {r['faces']} | {r['groups']} | {r['attitudes']} | {why} | "
                     f"{', '.join(map(str, r['group_sizes']))} | {r['apparent_shapes_s']:.1f} | {r['groups_s']:.1f} |")
    lines += ["", "Target (issue 5): compile time <= 60 s per part (the whole tree; this is its first stage)."]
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
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "tree.json", json.dumps(res, indent=2) + "\n")
    atomic_write_text(out / "tree.md", report(res))
    print(report(res))


if __name__ == "__main__":
    main()
