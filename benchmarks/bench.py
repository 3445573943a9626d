"""The time of ``binpick bench`` on the default, cold and warm.

Usage::

    python benchmarks/bench.py [--runs cold warm] [--out DIR]

``cold``: a fresh cache (the tree compiled; the built-in parts' convex hulls ship with the
package) and a fresh work folder (every scene dropped and rendered), as on a new machine; ``warm``: the same run again,
the tree and the scenes read back (the picks are simulated and re-rendered every time).
Each run is ``binpick bench`` in its own process, with its default settings. Writes
``benchmarks/results/bench.json`` and ``.md`` with the machine named, each run's stage times
and the numbers it printed.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.machine import machine, write_results  # noqa: E402


def run(kind, cache, work, out):
    env = dict(os.environ, BINPICK_CACHE_DIR=str(cache))
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run(["binpick", "bench", "--work", str(work), "--out", str(out)], env=env, cwd=ROOT.parent,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"binpick bench ({kind}) failed with {proc.returncode}: {proc.stderr.strip()[-2000:]}")
    report = json.loads((out / "report.json").read_text())
    rec = report["recognition"]["holed_block"]
    pick = report["picking"]["holed_block"]
    return {"run": kind, "load_before": load, "wall_s": wall, "report_s": report["seconds"],
            "timings": report["timings"],
            "tree_s": report["parts"]["holed_block"]["tree"]["seconds"],
            "tree_cached": report["parts"]["holed_block"]["tree"]["cached"],
            "AR": rec["AR"], "targets": rec["targets"], "top5_correct": rec["top5_correct"],
            "attitude_right": rec["attitude_right"], "picks": f"{pick['successes']}/{pick['attempts']}",
            "settings": report["settings"], "printed": proc.stdout.strip()}


def report_md(res):
    m = res["machine"]
    lines = ["# `binpick bench` on the default", "",
             f"Machine: {m['cpu']}, {m['cores']} cores, {m['memory_gib']} GiB, Python {m['python']}, "
             f"mitsuba {m['mitsuba']}, {m['system']}. Measured {res['date']}; the 1-minute load average before "
             "each run is in the table (nothing else was running; the warm run starts right after the cold one, "
             "whose load it still shows).", "",
             "Default settings: 2 scenes of 20 holed_block in the 0.30 x 0.20 x 0.08 m tray at `default` quality, "
             "`sweep` verification, 5 vision-policy suction picks seen at `fast`. `cold`: a fresh cache and work "
             "folder (tree compiled, scenes rendered; the built-in parts' hulls ship); `warm`: the same again, "
             "tree and scenes read back.", "",
             "| run | load before | wall s | tree s | scenes s | recognition s (2 scenes, maps and scoring in) | "
             "picking s (5 picks) | report s | AR | top-5 | picks |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["runs"]:
        t = r["timings"]
        tree = f"{r['tree_s']:.0f}" + (" (cached)" if r["tree_cached"] else "")
        lines.append(f"| {r['run']} | {r['load_before']:.2f} | {r['wall_s']:.0f} | {tree} "
                     f"| {t.get('scenes_s', 0):.0f} | {t.get('recognition_s', 0):.0f} | {t.get('picking_s', 0):.0f} | "
                     f"{t.get('report_s', 0):.0f} | {r['AR']:.3f} | {100 * (r['top5_correct'] or 0):.0f}% | "
                     f"{r['picks']} |")
    lines += ["", "The wall time includes the process's start and Mitsuba's first kernels; the stage times are the "
              "report's own. The same recipe and seed give the same scenes, so both runs score the same poses "
              "unless the picks differ (the picks' images are rendered again each run, with the same seeds).", ""]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", nargs="+", choices=("cold", "warm"), default=["cold", "warm"])
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args(argv)
    runs = []
    with tempfile.TemporaryDirectory(prefix="binpick-bench-") as tmp:
        tmp = Path(tmp)
        for kind in args.runs:
            runs.append(run(kind, tmp / "cache", tmp / "work", tmp / f"report-{kind}"))
            print(f"{kind}: {runs[-1]['wall_s']:.0f} s", flush=True)
    res = {"machine": machine("mitsuba", "drjit", "pybullet"), "date": time.strftime("%Y-%m-%d"), "runs": runs}
    write_results(args.out, "bench", res, report_md)


if __name__ == "__main__":
    main()
