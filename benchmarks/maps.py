"""Vision-maps benchmark: how close the needle, binary/region, edge and depth maps of rendered
scenes are to their ground truth, and how long they take.

Usage::

    python benchmarks/maps.py [--scenes 10] [--count 30] [--quality default] [--zeniths 40 20]

Writes ``benchmarks/results/maps.json`` and ``benchmarks/results/maps.md`` with the machine
named. Each scene is dropped and rendered (not timed), then :func:`vision.maps.compute_maps`
is timed and :func:`vision.evaluate.evaluate_maps` scores it. The light zenith is varied
because it decides how much of a deep bin all three lights reach.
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

from scenes.files import atomic_write_text  # noqa: E402
from scenes.library import load_part  # noqa: E402
from scenes.recipe import PartCount, RigSpec, SceneRecipe  # noqa: E402

from benchmarks.machine import machine  # noqa: E402

PART = "holed_block"
TARGETS = {
    "needle median error (parts)": "<= 2 deg", "solved of lit-by-all-three": ">= 95%",
    "depth median error": "<= 2 mm", "depth coverage of solved": ">= 80%",
    "instances (visible >= 0.5) matched at IoU >= 0.8": ">= 90%", "maps time": "<= 1 s",
}


def run(scenes, count, preset, zeniths):
    from sim.scene_folder import render_scene
    from vision.evaluate import evaluate_maps
    from vision.maps import compute_maps

    parts = {PART: load_part(PART)}
    rows = []
    for zenith in zeniths:
        for seed in range(scenes):
            recipe = SceneRecipe(parts=(PartCount(PART, count),), seed=seed, rig=RigSpec(light_zenith_deg=zenith))
            scene = render_scene(recipe, preset, parts=parts)
            compute_maps(scene.images, scene.cameras, scene.lights, recipe.bin)  # warm caches
            t0 = time.perf_counter()
            maps = compute_maps(scene.images, scene.cameras, scene.lights, recipe.bin)
            seconds = time.perf_counter() - t0
            m = evaluate_maps(maps, scene.truths, scene.instances)
            n, d, r, e = m["needle"][0], m["depth"], m["regions"], m["edges"]
            rows.append({
                "zenith_deg": zenith, "seed": seed, "seconds": seconds,
                "needle_median_deg": n["error_deg"]["median"], "needle_p90_deg": n["error_deg"]["p90"],
                "needle_median_deg_parts": n["error_deg_parts"]["median"],
                "needle_p90_deg_parts": n["error_deg_parts"]["p90"],
                "solved_of_lit3": n["solved_of_lit3"], "solved_not_lit3": n["solved_not_lit3"],
                "solved_of_lit3_parts": n["solved_of_lit3_parts"], "solved_not_lit3_parts": n["solved_not_lit3_parts"],
                "lit3_of_parts": n["lit3_of_parts"],
                "regions": r["count"], "candidates": r["candidates"], "matched_fraction": r["matched_fraction"],
                "median_best_iou": r["median_best_iou"], "over": r["over_segmented"], "under": r["under_segmented"],
                "edge_recall": e["recall"], "edge_precision": e["precision"],
                "depth_median_mm": d["error_mm"]["median"], "depth_p90_mm": d["error_mm"]["p90"],
                "depth_coverage_of_solved": d["coverage_of_solved"],
                "depth_median_mm_solved_parts": d["error_mm_solved_parts"]["median"],
                "depth_coverage_of_solved_parts": d["coverage_of_solved_parts"],
                "depth_median_mm_parts": d["error_mm_parts"]["median"], "depth_coverage_of_parts": d["coverage_of_parts"],
            })
            logging.info("zenith %g seed %d: %s", zenith, seed, {k: round(v, 3) if isinstance(v, float) else v
                                                                  for k, v in rows[-1].items()})
    return rows


def report(res):
    m = res["machine"]
    lines = ["# Vision maps benchmark", "",
             f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, opencv {m['opencv-python-headless']}, "
             f"{m['system']}.",
             f"{res['scenes']} scenes of {res['count']} `{res['part']}` at `{res['quality']}` quality per light zenith; "
             "camera 0; medians over scenes (each scene's value is itself a median or fraction over its pixels).", "",
             "Part pixels only, except where marked *all* (the bin floor is most of the solved pixels "
             "and renders without the parts' interreflection).", "",
             "| light zenith | needle err median | needle err p90 | solved of lit-by-3 (all) | solved but shadowed "
             "(all) | lit-by-3 of part px | regions | matched IoU>=0.8 | median best IoU | edges R / P | "
             "depth err, solved part px | coverage of solved part px | depth err / coverage, all part px | "
             "maps s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for z in res["zeniths"]:
        rs = [r for r in res["rows"] if r["zenith_deg"] == z]

        def med(k):
            return float(np.median([r[k] for r in rs if r[k] is not None]))

        lines.append(
            f"| {z:g} deg | {med('needle_median_deg_parts'):.2f} deg | {med('needle_p90_deg_parts'):.1f} deg | "
            f"{100 * med('solved_of_lit3_parts'):.1f}% ({100 * med('solved_of_lit3'):.1f}%) | "
            f"{100 * med('solved_not_lit3_parts'):.1f}% ({100 * med('solved_not_lit3'):.1f}%) | "
            f"{100 * med('lit3_of_parts'):.0f}% | {med('regions'):.0f} | {100 * med('matched_fraction'):.0f}% | "
            f"{med('median_best_iou'):.2f} | {med('edge_recall'):.2f} / {med('edge_precision'):.2f} | "
            f"{med('depth_median_mm_solved_parts'):.2f} mm | {100 * med('depth_coverage_of_solved_parts'):.0f}% | "
            f"{med('depth_median_mm_parts'):.2f} mm / {100 * med('depth_coverage_of_parts'):.0f}% | "
            f"{max(r['seconds'] for r in rs):.2f} (max) |")
    lines += ["", "Targets (issue 4, at the default rig): " + "; ".join(f"{k} {v}" for k, v in res["targets"].items())]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=10)
    ap.add_argument("--count", type=int, default=30)
    ap.add_argument("--quality", default="default")
    ap.add_argument("--zeniths", type=float, nargs="+", default=[40.0, 20.0])
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rows = run(args.scenes, args.count, args.quality, args.zeniths)
    res = {"machine": machine("opencv-python-headless", "mitsuba"), "part": PART, "scenes": args.scenes,
           "count": args.count, "quality": args.quality, "zeniths": args.zeniths, "targets": TARGETS, "rows": rows}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "maps.json", json.dumps(res, indent=2) + "\n")
    atomic_write_text(out / "maps.md", report(res))
    print(report(res))


if __name__ == "__main__":
    main()
