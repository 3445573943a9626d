"""Vision-maps benchmark: how close the needle, binary/region, edge and depth maps of rendered
scenes are to their ground truth, and how long they take.

Usage::

    python benchmarks/maps.py [--scenes 10] [--count 30] [--quality default] [--configs default tray]

Writes ``benchmarks/results/maps.json`` and ``benchmarks/results/maps.md`` with the machine
named. Each scene is dropped and rendered (not timed), then :func:`vision.maps.compute_maps`
is timed and :func:`vision.evaluate.evaluate_maps` scores it; the needle map is also scored
without the interreflection correction, for comparison. Two configurations: the default
(light zenith 40 deg, the 0.30 x 0.20 x 0.15 m bin), and the same rig over a 0.08 m deep tray,
because how much of the pile all three lights reach decides what the binary map can hold.
"""

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scenes.library import load_part  # noqa: E402
from scenes.recipe import BinSpec, PartCount, RigSpec, SceneRecipe  # noqa: E402

from benchmarks.machine import machine, write_results  # noqa: E402

PART = "holed_block"
TARGETS = {
    "needle median error (parts)": "<= 2 deg", "solved of lit-by-all-three": ">= 95%",
    "depth median error": "<= 2 mm", "depth coverage of solved": ">= 80%",
    "instances (visible >= 0.5) matched at IoU >= 0.8": ">= 90%", "maps time": "<= 1 s",
}
CONFIGS = {
    "default": ("light zenith 40 deg, bin 0.15 m deep (the defaults)", RigSpec(), BinSpec()),
    "tray": ("light zenith 40 deg, tray 0.08 m deep", RigSpec(), BinSpec(inner_size=(0.30, 0.20, 0.08))),
    "zenith20": ("light zenith 20 deg, bin 0.15 m deep", RigSpec(light_zenith_deg=20.0), BinSpec()),
}


def run(scenes, count, preset, configs):
    from sim.scene_folder import render_scene
    from vision.evaluate import evaluate_maps
    from vision.maps import compute_maps, depth_range
    from vision.stereo import needle_stereo_depth

    parts = {PART: load_part(PART)}
    rows = []
    for config in configs:
        _, rig, bin_spec = CONFIGS[config]
        for seed in range(scenes):
            recipe = SceneRecipe(parts=(PartCount(PART, count),), seed=seed, rig=rig, bin=bin_spec)
            scene = render_scene(recipe, preset, parts=parts)
            args = (scene.images, scene.cameras, scene.lights, recipe.bin)
            compute_maps(*args)  # warm caches
            t0 = time.perf_counter()
            maps = compute_maps(*args)
            seconds = time.perf_counter() - t0
            m = evaluate_maps(maps, scene.truths, scene.instances, camera=scene.cameras[0], bin_spec=recipe.bin)
            plain = evaluate_maps(compute_maps(*args, interreflection=False), scene.truths, scene.instances)
            t0 = scene.truths[0]
            zr = depth_range(scene.cameras[0], recipe.bin)
            nd = needle_stereo_depth(maps.needles[0], maps.needles[1], scene.cameras[0], scene.cameras[1], z_range=zr)
            on_part = t0.instances >= 0
            sp = maps.needles[0].solved & on_part
            known = np.isfinite(nd)
            nerr = np.abs(nd - t0.depth) * 1e3
            n, d, r, e = m["needle"][0], m["depth"], m["regions"], m["edges"]
            p = plain["needle"][0]
            rows.append({
                "config": config, "seed": seed, "seconds": seconds,
                "needle_median_deg_parts": n["error_deg_parts"]["median"], "needle_p90_deg_parts": n["error_deg_parts"]["p90"],
                "plain_needle_median_deg_parts": p["error_deg_parts"]["median"],
                "plain_needle_p90_deg_parts": p["error_deg_parts"]["p90"],
                "plain_solved_of_lit3": p["solved_of_lit3"], "plain_solved_not_lit3_parts": p["solved_not_lit3_parts"],
                "solved_of_lit3": n["solved_of_lit3"], "solved_not_lit3": n["solved_not_lit3"],
                "solved_of_lit3_parts": n["solved_of_lit3_parts"], "solved_not_lit3_parts": n["solved_not_lit3_parts"],
                "lit3_of_parts": n["lit3_of_parts"],
                "regions": r["count"], "candidates": r["candidates"],
                "matched_detectable": r["detectable"]["matched_fraction"],
                "median_iou_detectable": r["detectable"]["median_best_iou"],
                "over_detectable": r["detectable"]["over_segmented"], "under_detectable": r["detectable"]["under_segmented"],
                "matched_visible": r["visible"]["matched_fraction"],
                "detectable_candidates": r["detectable_candidates"],
                "matched_of_detectable_candidates": r["matched_fraction_of_detectable_candidates"],
                "edge_recall": e["recall"], "edge_precision": e["precision"],
                "depth_median_mm_solved_parts": d["error_mm_solved_parts"]["median"],
                "depth_coverage_of_solved_parts": d["coverage_of_solved_parts"],
                "depth_median_mm_solved": d["error_mm"]["median"], "depth_coverage_of_solved": d["coverage_of_solved"],
                "depth_median_mm_parts": d["error_mm_parts"]["median"], "depth_coverage_of_parts": d["coverage_of_parts"],
                "depth_median_mm_solved_in_bin": d["error_mm_solved_in_bin"]["median"],
                "depth_coverage_of_solved_in_bin": d["coverage_of_solved_in_bin"],
                "needle_stereo_median_mm_solved_parts": float(np.median(nerr[known & sp])) if (known & sp).any() else None,
                "needle_stereo_coverage_of_solved_parts": float((known & sp).sum() / max(sp.sum(), 1)),
                "needle_stereo_median_mm_parts": (float(np.median(nerr[known & on_part])) if (known & on_part).any()
                                                  else None),
                "needle_stereo_coverage_of_parts": float((known & on_part).sum() / max(on_part.sum(), 1)),
            })
            logging.info("%s seed %d: %s", config, seed, {k: round(v, 3) if isinstance(v, float) else v
                                                          for k, v in rows[-1].items()})
    return rows


def report(res):
    m = res["machine"]
    lines = ["# Vision maps benchmark", "",
             f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, opencv {m['opencv-python-headless']}, "
             f"{m['system']}.",
             f"{res['scenes']} scenes of {res['count']} `{res['part']}` at `{res['quality']}` quality per configuration; "
             "camera 0; medians over scenes (each scene's value is itself a median or fraction over its pixels).", "",
             "Part pixels only, except where marked *all* (the bin floor is most of the solved pixels and, lit, "
             "has no error). *Plain*: photometric stereo without the interreflection correction.", ""]
    for config in res["configs"]:
        rs = [r for r in res["rows"] if r["config"] == config]

        def med(k):
            v = [r[k] for r in rs if r[k] is not None]
            return float(np.median(v)) if v else float("nan")

        lines += [f"## {CONFIGS[config][0]}", "",
                  "| map | measure | value |", "|---|---|---|",
                  f"| needle | angular error median / p90 | {med('needle_median_deg_parts'):.2f} / "
                  f"{med('needle_p90_deg_parts'):.1f} deg (plain: {med('plain_needle_median_deg_parts'):.2f} / "
                  f"{med('plain_needle_p90_deg_parts'):.1f} deg) |",
                  f"| binary | solved of the pixels lit by all three lights, all (parts) | "
                  f"{100 * med('solved_of_lit3'):.1f}% ({100 * med('solved_of_lit3_parts'):.1f}%); plain "
                  f"{100 * med('plain_solved_of_lit3'):.1f}% |",
                  f"| binary | solved part pixels that lie in a shadow | {100 * med('solved_not_lit3_parts'):.1f}% "
                  f"(plain {100 * med('plain_solved_not_lit3_parts'):.1f}%) |",
                  f"| binary | part pixels lit by all three lights (the most it can hold) | "
                  f"{100 * med('lit3_of_parts'):.0f}% |",
                  f"| regions | count; candidates (visible >= 0.5) | {med('regions'):.0f}; {med('candidates'):.0f} |",
                  f"| regions | candidates matched at IoU >= 0.8 against their pixels lit by all three; median best IoU | "
                  f"{100 * med('matched_detectable'):.0f}%; {med('median_iou_detectable'):.2f} |",
                  f"| regions | over- / under-segmented instances / regions | {med('over_detectable'):.0f} / "
                  f"{med('under_detectable'):.0f} |",
                  f"| regions | candidates matched against all their visible pixels | {100 * med('matched_visible'):.0f}% |",
                  f"| regions | candidates at least half lit by all three: count; matched | "
                  f"{med('detectable_candidates'):.0f}; {100 * med('matched_of_detectable_candidates'):.0f}% |",
                  f"| edges | recall / precision (2 px) | {med('edge_recall'):.2f} / {med('edge_precision'):.2f} |",
                  f"| depth | error median, coverage: solved part pixels | {med('depth_median_mm_solved_parts'):.2f} mm, "
                  f"{100 * med('depth_coverage_of_solved_parts'):.0f}% |",
                  f"| depth | the same over the solved pixels inside the bin | "
                  f"{med('depth_median_mm_solved_in_bin'):.2f} mm, {100 * med('depth_coverage_of_solved_in_bin'):.0f}% |",
                  f"| depth | the same over all solved pixels (the ground around the bin too) | "
                  f"{med('depth_median_mm_solved'):.2f} mm, {100 * med('depth_coverage_of_solved'):.0f}% |",
                  f"| depth | the same over all part pixels | {med('depth_median_mm_parts'):.2f} mm, "
                  f"{100 * med('depth_coverage_of_parts'):.0f}% |",
                  f"| depth, matching needle maps | solved part pixels; all part pixels | "
                  f"{med('needle_stereo_median_mm_solved_parts'):.2f} mm, "
                  f"{100 * med('needle_stereo_coverage_of_solved_parts'):.0f}%; "
                  f"{med('needle_stereo_median_mm_parts'):.2f} mm, {100 * med('needle_stereo_coverage_of_parts'):.0f}% |",
                  f"| time | all maps of a scene, median / max | {med('seconds'):.2f} / "
                  f"{max(r['seconds'] for r in rs):.2f} s |", ""]
    lines += ["Targets (issue 4): " + "; ".join(f"{k} {v}" for k, v in res["targets"].items())]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=10)
    ap.add_argument("--count", type=int, default=30)
    ap.add_argument("--quality", default="default")
    ap.add_argument("--configs", nargs="+", default=["default", "tray"], choices=sorted(CONFIGS))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rows = run(args.scenes, args.count, args.quality, args.configs)
    res = {"machine": machine("opencv-python-headless", "mitsuba"), "part": PART, "scenes": args.scenes,
           "count": args.count, "quality": args.quality, "configs": args.configs, "targets": TARGETS, "rows": rows}
    write_results(args.out, "maps", res, report)


if __name__ == "__main__":
    main()
