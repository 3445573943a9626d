"""Rendering benchmark: seconds per scene (drop, 6 images, ground truth) by preset, image
size and part count; pixel noise at ``default``; Blender Cycles at equal noise.

Usage::

    python benchmarks/render.py [--counts 10 30 60] [--seeds 2] [--high] [--cycles]

Writes ``benchmarks/results/render.json`` and ``benchmarks/results/render.md`` with the
machine named.

Timing is wall-clock seconds of :func:`sim.scene_folder.render_scene` (the drop, the six
images and the ground-truth pass) with Mitsuba's kernels already compiled (a first scene in
a fresh process is run and not counted; its time is reported as ``cold``). Writing the
folder is timed separately.

Noise. Each of the six images is rendered a second time with another sampler seed; the noise
of one image at a pixel is ``|a - b| / sqrt(2)`` over the mean ``(a + b) / 2`` (the standard
deviation of a single render, relative), and its median is taken over *lit part pixels*:
pixels whose centre sees a part that the image's light reaches (``CameraTruth.lit``).

Cycles (``--cycles``; needs ``bpy`` in a separate environment, see ``benchmarks/cycles.py``):
the same scene, camera and light rendered by Blender Cycles on the CPU at increasing sample
counts until its median noise on the same pixels matches Mitsuba's ``default``; the time
ratio is Cycles' render seconds at that count over Mitsuba's seconds per image.
"""

import argparse
import json
import logging
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scenes.files import atomic_write_text  # noqa: E402
from scenes.library import load_part  # noqa: E402
from scenes.recipe import PartCount, SceneRecipe  # noqa: E402
from sim.rig import Quality, quality  # noqa: E402

from benchmarks.machine import machine, write_results  # noqa: E402

PART = "holed_block"
TARGETS = {"default": "<= 20 s per 30-part scene, median noise <= 1%", "preview": "<= 2 s per scene"}


def recipe(count, seed):
    return SceneRecipe(parts=(PartCount(PART, count),), seed=seed)


def time_scene(r, preset, parts):
    from sim.scene_folder import render_scene, write_scene

    t0 = time.perf_counter()
    steps = {}
    last = [t0, None]

    def progress(text):
        now = time.perf_counter()
        if last[1] is not None:
            steps[last[1]] = steps.get(last[1], 0.0) + now - last[0]
        last[:] = [now, text.split(" ")[0]]

    scene = render_scene(r, preset, parts=parts, progress=progress)
    total = time.perf_counter() - t0
    steps[last[1]] = steps.get(last[1], 0.0) + time.perf_counter() - last[0]
    with tempfile.TemporaryDirectory() as tmp:
        t1 = time.perf_counter()
        write_scene(scene, Path(tmp) / "s")
        write = time.perf_counter() - t1
    return scene, {"seconds": total, "drop_s": steps.get("dropping", 0.0), "images_s": steps.get("rendering", 0.0),
                   "truth_s": steps.get("casting", 0.0), "write_s": write}


def relative_noise(a, b, mask):
    mean = (a + b) / 2
    ok = mask & (mean > 1e-6)
    return float(np.median(np.abs(a - b)[ok] / math.sqrt(2) / mean[ok]))


def noise_of_scene(scene, parts, preset):
    """Median relative noise of each image over its lit part pixels, from a second render."""
    from sim.render import Renderer, render_seed, scene_surfaces

    from sim.drop import Instance

    instances = [Instance(i.id, i.part, i.T_world_obj) for i in scene.instances]
    r = Renderer(scene_surfaces(scene.recipe, instances, parts), scene.cameras, scene.lights, preset)
    out, pooled = [], []
    for c in range(len(scene.cameras)):
        for l in range(len(scene.lights)):
            a, b = scene.images[c, l], r.image(c, l, render_seed(scene.recipe.seed + 10**6, c, l))
            mask = scene.truths[c].lit[l] & (scene.truths[c].instances >= 0) & ((a + b) / 2 > 1e-6)
            out.append(relative_noise(a, b, mask))
            pooled.append(np.abs(a - b)[mask] / math.sqrt(2) / ((a + b) / 2)[mask])
    return out + [float(np.median(np.concatenate(pooled)))], r


def sampler_sweep(scene, parts):
    """Seconds and noise of one 640x480 image for a few sampler settings."""
    from sim.drop import Instance
    from sim.render import Renderer, scene_surfaces

    instances = [Instance(i.id, i.part, i.T_world_obj) for i in scene.instances]
    surfaces = scene_surfaces(scene.recipe, instances, parts)
    mask = scene.truths[0].lit[0] & (scene.truths[0].instances >= 0)
    rows = []
    for sampler, spp, passes in (("ldsampler", 16, 1), ("multijitter", 16, 1), ("multijitter", 16, 2),
                                 ("ldsampler", 16, 3), ("ldsampler", 64, 1), ("ldsampler", 256, 1)):
        q = Quality(f"{sampler}-{spp}x{passes}", 640, 480, spp, 3, sampler, passes)
        r = Renderer(surfaces, scene.cameras, scene.lights, q)
        r.image(0, 0, 1)  # compile
        t0 = time.perf_counter()
        a = r.image(0, 0, 2)
        seconds = time.perf_counter() - t0
        rows.append({"sampler": sampler, "spp": spp, "passes": passes, "image_s": seconds,
                     "noise": relative_noise(a, r.image(0, 0, 3), mask)})
    return rows


def cycles_comparison(scene, parts, mitsuba_noise, mitsuba_image_s):
    from benchmarks.cycles import cycles_python, render_cycles
    from sim.drop import Instance
    from sim.render import scene_surfaces

    if cycles_python() is None:
        return {"skipped": "no bpy environment (see benchmarks/cycles.py)"}
    instances = [Instance(i.id, i.part, i.T_world_obj) for i in scene.instances]
    surfaces = scene_surfaces(scene.recipe, instances, parts)
    cam, light = scene.cameras[0], scene.lights[0]
    mask = scene.truths[0].lit[0] & (scene.truths[0].instances >= 0)
    rows = []
    for samples in (32, 48, 64, 80, 96, 128, 192, 256):  # noise is not monotonic between powers of two
        a, seconds = render_cycles(surfaces, cam, light, samples=samples, seed=1, max_depth=scene.quality.max_depth)
        b, _ = render_cycles(surfaces, cam, light, samples=samples, seed=2, max_depth=scene.quality.max_depth)
        ratio = float(np.median(((a + b) / 2)[mask] / scene.images[0, 0][mask]))
        rows.append({"samples": samples, "render_s": seconds, "noise": relative_noise(a, b, mask),
                     "median_ratio_to_mitsuba": ratio})
        logging.info("cycles %d samples: %.2f s, noise %.4f", samples, seconds, rows[-1]["noise"])
        if rows[-1]["noise"] <= mitsuba_noise:
            break
    equal = next((r for r in rows if r["noise"] <= mitsuba_noise), None)
    return {"rows": rows, "mitsuba_noise": mitsuba_noise, "mitsuba_image_s": mitsuba_image_s,
            "equal_noise_samples": equal and equal["samples"],
            "time_ratio": equal and equal["render_s"] / mitsuba_image_s}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--report-only", action="store_true", help="rewrite render.md from render.json")
    ap.add_argument("--counts", type=int, nargs="+", default=[10, 30, 60])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--high", action="store_true", help="also time one 30-part scene at the high preset")
    ap.add_argument("--cycles", action="store_true", help="compare with Blender Cycles (needs bpy)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args(argv)
    args.counts = sorted(set(args.counts) | {30})  # the targets and the noise are stated at 30 parts
    out = Path(args.out)
    if args.report_only:
        results = json.loads((out / "render.json").read_text())
        results["targets"] = TARGETS
        atomic_write_text(out / "render.md", report(results))
        return
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from sim.backend import mitsuba

    _, variant = mitsuba()
    parts = {PART: load_part(PART)}
    t0 = time.perf_counter()
    time_scene(recipe(5, 999), "preview", parts)
    cold = time.perf_counter() - t0
    rows = []
    presets = [(name, quality(name)) for name in ("preview", "fast", "default")]
    sizes = [Quality("320x240", 320, 240, 64, 3), Quality("1280x960", 1280, 960, 64, 3)]
    keep = {}
    for name, preset in presets:
        for n in args.counts:
            for seed in range(args.seeds):
                scene, timing = time_scene(recipe(n, seed), preset, parts)
                rows.append({"preset": name, "width": preset.width, "height": preset.height, "spp": preset.spp,
                             "passes": preset.passes, "sampler": preset.sampler,
                             "parts": n, "seed": seed, "drop_ok": scene.ok, **timing})
                logging.info("%s %d parts seed %d: %.2f s", name, n, seed, timing["seconds"])
                keep.setdefault((name, n), scene)
    for preset in sizes + ([quality("high")] if args.high else []):
        scene, timing = time_scene(recipe(30, 0), preset, parts)
        rows.append({"preset": preset.name, "width": preset.width, "height": preset.height, "spp": preset.spp,
                     "passes": preset.passes, "sampler": preset.sampler, "parts": 30, "seed": 0, "drop_ok": scene.ok, **timing})
        logging.info("%s 30 parts: %.2f s", preset.name, timing["seconds"])
    default30 = keep[("default", 30)]
    noise, _ = noise_of_scene(default30, parts, quality("default"))
    preview_noise, _ = noise_of_scene(keep[("preview", 30)], parts, quality("preview"))
    fast_noise, _ = noise_of_scene(keep[("fast", 30)], parts, quality("fast"))
    sweep = sampler_sweep(default30, parts)
    image_s = next(r["image_s"] for r in sweep if r["sampler"] == "ldsampler" and r["spp"] == 64)
    cycles = cycles_comparison(default30, parts, noise[0], image_s) if args.cycles else None
    results = {"machine": machine("mitsuba", "drjit"), "variant": variant, "part": PART, "cold_first_scene_s": cold,
               "targets": TARGETS, "scenes": rows, "noise_default_30": noise, "noise_preview_30": preview_noise,
               "noise_fast_30": fast_noise,
               "sampler_sweep": sweep, "cycles": cycles}
    write_results(out, "render", results, report)


def report(res):
    m = res["machine"]
    lines = [
        "# Rendering benchmark", "",
        f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, Mitsuba {m['mitsuba']} "
        f"({res['variant']}), drjit {m['drjit']}, {m['system']}.",
        f"Part: {res['part']}. Seconds are wall-clock per scene: drop + 6 images + ground truth. A 5-part preview "
        f"scene rendered first loads Mitsuba and its kernels ({res['cold_first_scene_s']:.1f} s with drjit's kernel "
        "cache on disk) and is not counted.", "",
        "| preset | size | samples per pixel | parts | scenes | mean s | max s | drop s | 6 images s | truth s | write s "
        "| target |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    groups = {}
    for r in res["scenes"]:
        spp = f"{r['passes']} x {r['spp']} {r['sampler']}" if r["passes"] > 1 else f"{r['spp']} {r['sampler']}"
        groups.setdefault((r["preset"], r["width"], r["height"], spp, r["parts"]), []).append(r)
    for (preset, w, h, spp, n), rs in groups.items():
        s = [r["seconds"] for r in rs]
        mean = lambda k: np.mean([r[k] for r in rs])  # noqa: E731
        target = res["targets"].get(preset, "") if n == 30 else ""
        lines.append(f"| {preset} | {w}x{h} | {spp} | {n} | {len(rs)} | {np.mean(s):.2f} | {max(s):.2f} | "
                     f"{mean('drop_s'):.2f} | {mean('images_s'):.2f} | {mean('truth_s'):.2f} | {mean('write_s'):.2f} "
                     f"| {target} |")
    nd, npv, nf = res["noise_default_30"], res["noise_preview_30"], res["noise_fast_30"]
    lines += ["", "Median relative noise over lit part pixels, 30 parts (per image: cam0 light0..2, cam1 light0..2; "
              "then over the six images' lit part pixels pooled):", ""]
    for name, v in (("default", nd), ("fast", nf), ("preview", npv)):
        lines.append(f"- {name}: {', '.join(f'{100 * x:.2f}%' for x in v[:-1])}; pooled {100 * v[-1]:.2f}%")
    lines += [
              "", "Samplers at 640x480, depth 3, 30 parts (cam0 light0, one image):", "",
              "| sampler | spp x passes | s per image | 6 images s | median noise |", "|---|---|---|---|---|"]
    for r in res["sampler_sweep"]:
        lines.append(f"| {r['sampler']} | {r['spp']} x {r['passes']} | {r['image_s']:.2f} | {6 * r['image_s']:.1f} | "
                     f"{100 * r['noise']:.2f}% |")
    cy = res.get("cycles")
    if cy:
        lines += ["", "## Blender Cycles (CPU) on the same scene, camera and light", ""]
        if "skipped" in cy:
            lines.append(f"Skipped: {cy['skipped']}.")
        else:
            lines += ["| samples | render s | median noise | Cycles / Mitsuba level |", "|---|---|---|---|"]
            for r in cy["rows"]:
                lines.append(f"| {r['samples']} | {r['render_s']:.2f} | {100 * r['noise']:.2f}% | "
                             f"{r['median_ratio_to_mitsuba']:.3f} |")
            if cy["equal_noise_samples"]:
                lines.append(f"\nAt equal median noise ({100 * cy['mitsuba_noise']:.2f}%, Mitsuba default, 64 spp, "
                             f"{cy['mitsuba_image_s']:.2f} s per image) Cycles needs {cy['equal_noise_samples']} "
                             f"samples: {cy['time_ratio']:.2f}x Mitsuba's time.")
            else:
                lines.append("\nCycles did not reach Mitsuba's noise within the sample counts tried.")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
