"""Settle-time benchmark: drop N parts (10, 30, 60) over 10 seeds, time it, write results.

Usage::

    python benchmarks/settle.py [--part NAME] [--seeds 10] [--counts 10 30 60]

Writes ``benchmarks/results/settle.json`` and ``benchmarks/results/settle.md`` with the
machine named. Settle time is wall-clock seconds of :func:`sim.drop.drop`, every re-drop
included (the convex decomposition is cached beforehand and not counted).
"""

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scenes.decompose import hull_file  # noqa: E402
from scenes.files import atomic_write_text  # noqa: E402
from scenes.library import load_part  # noqa: E402
from scenes.recipe import PartCount, SceneRecipe  # noqa: E402
from sim.drop import drop  # noqa: E402

from benchmarks.machine import machine as _machine  # noqa: E402

TARGETS = {30: "mean <= 1.0 s and max <= 2.0 s", 60: "p95 <= 5 s"}


def machine():
    return _machine("pybullet", "coacd")


def run(part, counts, seeds):
    hull_file(load_part(part).mesh)  # decomposition cached before timing
    rows = []
    for n in counts:
        for seed in range(seeds):
            recipe = SceneRecipe(parts=(PartCount(part, n),), seed=seed)
            t0 = time.perf_counter()
            result = drop(recipe)
            wall = time.perf_counter() - t0
            rows.append({"count": n, "seed": seed, "wall_s": wall, "sim_s": result.sim_time,
                         "steps": result.steps, "attempt": result.attempt, "ok": result.ok,
                         "max_penetration_mm": result.max_penetration * 1e3})
            logging.info("%d parts seed %d: %.2f s wall, %.2f s simulated, attempt %d, ok %s",
                         n, seed, wall, result.sim_time, result.attempt, result.ok)
    return rows


def summarise(rows, counts):
    out = {}
    for n in counts:
        r = [x for x in rows if x["count"] == n]
        wall = np.array([x["wall_s"] for x in r])
        steps = sum(x["steps"] for x in r)
        out[n] = {
            "mean_s": float(wall.mean()), "max_s": float(wall.max()), "p95_s": float(np.percentile(wall, 95)),
            "mean_sim_s": float(np.mean([x["sim_s"] for x in r])),
            "p95_sim_s": float(np.percentile([x["sim_s"] for x in r], 95)),
            "steps_per_s": steps / float(wall.sum()),  # of the accepted attempts, re-drops counted as time
            "redrops": int(sum(x["attempt"] for x in r)), "failed": int(sum(not x["ok"] for x in r)),
        }
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", default="holed_block")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--counts", type=int, nargs="+", default=[10, 30, 60])
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rows = run(args.part, args.counts, args.seeds)
    summary = summarise(rows, args.counts)
    info = {"benchmark": "settle", "part": args.part, "seeds": args.seeds, "machine": machine(),
            "date": time.strftime("%Y-%m-%d"), "summary": {str(k): v for k, v in summary.items()}, "runs": rows}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "settle.json", json.dumps(info, indent=2) + "\n")
    m = info["machine"]
    lines = [
        "# Settle time", "",
        f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, pybullet {m['pybullet']}, {m['system']}.",
        f"Date: {info['date']}. Part: `{args.part}`, {args.seeds} seeds per count, default physics settings.",
        "Settle time = wall-clock seconds of `sim.drop.drop`, re-drops included; steps/s = physics steps",
        "of the accepted attempts over all wall time. Simulated seconds are deterministic; wall-clock",
        "seconds on this shared VM varied by up to 25% between identical runs (30 parts: 443 against",
        "568 steps/s), so a target within that margin can read met or not met from run to run.", "",
        "| parts | mean s | p95 s | max s | simulated s, mean / p95 | steps/s | re-drops | failed | target |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for n, s in summary.items():
        target = TARGETS.get(n, "")
        if n == 30:
            target += " : " + ("met" if s["mean_s"] <= 1.0 and s["max_s"] <= 2.0 else "NOT met")
        if n == 60:
            target += " : " + ("met" if s["p95_s"] <= 5.0 else "NOT met")
        lines.append(f"| {n} | {s['mean_s']:.2f} | {s['p95_s']:.2f} | {s['max_s']:.2f} | {s['mean_sim_s']:.2f} / {s['p95_sim_s']:.2f} | "
                     f"{s['steps_per_s']:.0f} | {s['redrops']} | {s['failed']} | {target} |")
    atomic_write_text(out / "settle.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
