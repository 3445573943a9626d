"""The same scenes rendered by two Mitsuba variants: speed-up, and whether the images agree.

Usage::

    python benchmarks/variants.py [--variants llvm_ad_mono cuda_ad_mono] [--quality default] \\
        [--count 30] [--seeds 1 2] [--out DIR]

Each variant renders each seed with ``binpick scene`` in its own process
(``BINPICK_MITSUBA_VARIANT``), so the drop, the rig and the render seeds are the same and only
the variant differs. Per seed and image (2 cameras x 3 lights) the images are compared with
:func:`sim.agreement.image_agreement` over the pixels the light reaches directly (the ground
truth's ``lit``), against the preset's measured noise (:data:`NOISE`, from
``benchmarks/results/render.md``). Writes ``benchmarks/results/variants.json`` and ``.md``
with the machine named.

On a GPU machine, ``--variants llvm_ad_mono cuda_ad_mono`` gives the issue's speed-up and
agreement check. Without one, ``--variants llvm_ad_mono scalar_rgb --quality preview`` checks
the comparison itself on two CPU variants.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.machine import machine, write_results  # noqa: E402

# pooled median relative noise of one image, measured per preset (benchmarks/results/render.md)
NOISE = {"preview": 0.0195, "fast": 0.0103, "default": 0.0058}


def render(variant, seed, args, folder):
    env = dict(os.environ, BINPICK_MITSUBA_VARIANT=variant)
    cmd = ["binpick", "scene", "--part", args.part, "--count", str(args.count), "--seed", str(seed),
           "--quality", args.quality, "--out", str(folder)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{variant} seed {seed}: binpick scene failed ({proc.returncode}): {proc.stderr.strip()}")
    return time.perf_counter() - t0


def compare(a, b, noise):
    from sim.agreement import image_agreement

    rows = []
    for c in range(len(a.cameras)):
        for light in range(len(a.lights)):
            r = image_agreement(a.images[c, light], b.images[c, light], a.truths[c].lit[light], noise=noise)
            rows.append({"camera": c, "light": light, **r})
    return rows


def report(res):
    m = res["machine"]
    v0, v1 = res["variants"]
    lines = ["# The same scenes by two Mitsuba variants", "",
             f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, mitsuba {m['mitsuba']}, {m['system']}.",
             f"{res['count']} {res['part']} per scene, `{res['quality']}` quality, seeds "
             f"{', '.join(map(str, res['seeds']))}; each scene is `binpick scene` in its own process (startup "
             f"included). Images compared over directly lit pixels against {100 * res['noise']:.2f}% noise per "
             "image (agree: bias under 1% and median difference under twice what that noise gives).", "",
             f"| seed | {v0} s | {v1} s | speed-up | images agreeing | mean ratio (min-max) | median difference "
             "(max) | expected |", "|---|---|---|---|---|---|---|---|"]
    for s in res["seeds_rows"]:
        ratios = [r["mean_ratio"] for r in s["images"]]
        diffs = [r["median_relative_difference"] for r in s["images"]]
        lines.append(f"| {s['seed']} | {s['seconds'][v0]:.1f} | {s['seconds'][v1]:.1f} | "
                     f"{s['seconds'][v0] / s['seconds'][v1]:.2f} | {sum(r['agree'] for r in s['images'])} of "
                     f"{len(s['images'])} | {min(ratios):.4f}-{max(ratios):.4f} | {100 * max(diffs):.2f}% | "
                     f"{100 * s['images'][0]['expected']:.2f}% |")
    return "\n".join(lines + [""])


def main(argv=None):
    from sim.scene_folder import load_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs=2, default=["llvm_ad_mono", "cuda_ad_mono"])
    ap.add_argument("--quality", choices=tuple(NOISE), default="default")
    ap.add_argument("--part", default="holed_block")
    ap.add_argument("--count", type=int, default=30)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="binpick-variants-") as tmp:
        for seed in args.seeds:
            seconds = {v: render(v, seed, args, Path(tmp) / f"{v}-{seed}") for v in args.variants}
            a, b = (load_scene(Path(tmp) / f"{v}-{seed}") for v in args.variants)
            if not all(np.array_equal(x.T_world_obj, y.T_world_obj) for x, y in zip(a.instances, b.instances)):
                raise SystemExit(f"seed {seed}: the variants dropped different piles; the comparison needs one pile")
            rows.append({"seed": seed, "seconds": seconds, "images": compare(a, b, NOISE[args.quality])})
            print(f"seed {seed}: " + ", ".join(f"{v} {s:.1f} s" for v, s in seconds.items()), flush=True)
    res = {"machine": machine("mitsuba", "drjit"), "variants": args.variants, "quality": args.quality,
           "part": args.part, "count": args.count, "seeds": args.seeds, "noise": NOISE[args.quality],
           "seeds_rows": rows}
    write_results(args.out, "variants", res, report)


if __name__ == "__main__":
    main()
