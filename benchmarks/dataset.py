"""Dataset benchmark: throughput of :func:`sim.dataset.build_dataset` (``binpick dataset``) in
scenes per hour, by worker count, part count and image size.

Usage::

    python benchmarks/dataset.py [--scenes 6] [--quality default] [--counts 10 30 60]
                                 [--sizes 320x240 640x480] [--part holed_block]

Writes ``benchmarks/results/dataset.json`` and ``benchmarks/results/dataset.md`` with the
machine named (``--out`` elsewhere for a smoke test, e.g. ``--scenes 1 --quality preview
--counts 3 --sizes 80x60 160x120 --out /tmp/dataset-bench``).

Each row is one run of ``build_dataset`` into a new temporary folder, on the local process
pool: ``--scenes`` scenes of ``--part`` (seeds 0, 1, ...).

- *workers*: 1 worker (all cores' drjit threads) and one per core (one thread each) at
  ``--quality`` with 30 parts;
- *parts*: the part counts at ``--quality`` with one worker per core;
- *size*: the image sizes at ``--quality``'s samples per pixel and path depth, 30 parts, one
  worker per core.

The full run (the defaults) takes about 11 minutes on a quiet 2-core machine.

Throughput is scenes over the run's wall-clock seconds, startup included (spawning the
workers, loading Mitsuba, the first kernels). *Steady* is ``workers x 3600 / median seconds
per scene`` from the workers' own times, which leaves the startup (each worker's first
scene) out when ``--scenes`` is more than twice the workers. *CPU / wall* is the mean over
the scenes of the worker's CPU seconds (all its threads) over its wall-clock seconds: it
shows the drjit thread count taking effect (near the thread count when the renderer keeps
its threads busy).
"""

import argparse
import json
import logging
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scenes.files import atomic_write_text  # noqa: E402
from scenes.recipe import PartCount, SceneRecipe  # noqa: E402
from sim.rig import Quality, quality  # noqa: E402

from benchmarks.machine import machine, write_results  # noqa: E402

PARTS = 30


def size(text):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}; expected WIDTHxHEIGHT, e.g. 320x240") from None
    return w, h


def run_row(what, part, count, preset, scenes, workers):
    from sim.dataset import build_dataset, read_manifest
    from sim.dataset_tasks import cores

    workers = workers or cores()
    recipe = SceneRecipe(parts=(PartCount(part, count),), seed=0)
    with tempfile.TemporaryDirectory(prefix="binpick-dataset-bench-") as tmp:
        t0 = time.perf_counter()
        run = build_dataset(recipe, Path(tmp) / "d", scenes=scenes, quality=preset, workers=workers)
        wall = time.perf_counter() - t0
        entries = list(read_manifest(Path(tmp) / "d")["scenes"].values())
    seconds = [e["seconds"] for e in entries]
    row = {"what": what, "part": part, "parts": count, "quality": preset.name, "width": preset.width,
           "height": preset.height, "spp": preset.spp, "passes": preset.passes, "scenes": scenes,
           "workers": run.workers, "threads": run.threads, "seconds": wall, "scenes_per_hour": scenes / wall * 3600,
           "scene_seconds": seconds, "median_scene_s": statistics.median(seconds),
           "steady_scenes_per_hour": run.workers * 3600 / statistics.median(seconds),
           "cpu_per_wall": statistics.fmean(e["cpu_seconds"] / e["seconds"] for e in entries),
           "failed_piles": list(run.failed_piles)}
    logging.info("%s: %d parts %dx%d, %d x %d threads: %.1f s, %.0f scenes/h (steady %.0f), cpu/wall %.2f", what,
                 count, preset.width, preset.height, run.workers, run.threads, wall, row["scenes_per_hour"],
                 row["steady_scenes_per_hour"], row["cpu_per_wall"])
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=6, help="scenes per row (default: 6)")
    ap.add_argument("--quality", default="default", help="preset of the workers and parts rows (default: default)")
    ap.add_argument("--counts", type=int, nargs="+", default=[10, 30, 60], help="part counts (default: 10 30 60)")
    ap.add_argument("--sizes", type=size, nargs="+", default=[(320, 240), (640, 480)],
                    help="image sizes at the preset's spp (default: 320x240 640x480)")
    ap.add_argument("--part", default="holed_block")
    ap.add_argument("--report-only", action="store_true", help="rewrite dataset.md from dataset.json")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.report_only:
        atomic_write_text(out / "dataset.md", report(json.loads((out / "dataset.json").read_text())))
        return
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from sim.backend import mitsuba
    from sim.dataset_tasks import cores

    _, variant = mitsuba()
    preset = quality(args.quality)
    n = cores()
    count = PARTS if PARTS in args.counts else args.counts[len(args.counts) // 2]
    runs = {}

    def row(what, count, q, workers):
        key = (count, q.width, q.height, q.spp, q.passes, q.sampler, q.max_depth, workers)
        if key not in runs:
            runs[key] = run_row(what, args.part, count, q, args.scenes, workers)
        return dict(runs[key], what=what)

    t0 = time.perf_counter()
    rows = [row("workers", count, preset, 1), row("workers", count, preset, n)]
    rows += [row("parts", c, preset, n) for c in args.counts]
    for w, h in args.sizes:
        q = preset if (w, h) == (preset.width, preset.height) else Quality(
            f"{w}x{h}", w, h, preset.spp, preset.max_depth, preset.sampler, preset.passes)
        rows.append(row("size", count, q, n))
    results = {"machine": machine("mitsuba", "drjit", "ray"), "variant": variant, "part": args.part,
               "cores": n, "scenes_per_row": args.scenes, "seconds": time.perf_counter() - t0, "rows": rows}
    write_results(out, "dataset", results, report)


def report(res):
    m = res["machine"]
    lines = [
        "# Dataset benchmark (`binpick dataset`)", "",
        f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, Mitsuba {m['mitsuba']} ({res['variant']}), "
        f"drjit {m['drjit']}, {m['system']}.",
        f"Part: {res['part']}; {res['scenes_per_row']} scenes per row, each row a new dataset on the local process "
        f"pool (spawned workers); the whole benchmark took {res['seconds'] / 60:.1f} min.", "",
        "Scenes per hour: over the run's wall-clock time, startup included; steady: workers x 3600 / median seconds "
        "per scene in the workers. CPU / wall: a worker's CPU seconds (all threads) over its wall-clock seconds, "
        "per scene, mean.", "",
        "| measures | parts | size | spp | workers x threads | run s | scenes per hour | steady | median s per scene "
        "| CPU / wall |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in res["rows"]:
        spp = f"{r['passes']} x {r['spp']}" if r["passes"] > 1 else str(r["spp"])
        lines.append(f"| {r['what']} | {r['parts']} | {r['width']}x{r['height']} | {spp} | {r['workers']} x "
                     f"{r['threads']} | {r['seconds']:.1f} | {r['scenes_per_hour']:.0f} | "
                     f"{r['steady_scenes_per_hour']:.0f} | {r['median_scene_s']:.2f} | {r['cpu_per_wall']:.2f} |")
    failed = sorted({(r["parts"], k) for r in res["rows"] for k in r["failed_piles"]})
    if failed:
        lines += ["", "Piles that failed the drop's checks (written all the same): "
                  + ", ".join(f"{n} parts seed {k}" for n, k in failed) + "."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
