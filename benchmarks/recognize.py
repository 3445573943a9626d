"""Recognition benchmark: scenes of one built-in part each, recognised with its compiled tree
and scored like BOP (``sim/score.py``), per part and bin.

Usage::

    python benchmarks/recognize.py [--parts NAME ...] [--scenes N] [--count 30] \\
        [--bins 0.15 0.08] [--verify sweep] [--workers N] [--work DIR]

Scenes are rendered at ``default`` quality into ``--work`` (kept, so a rerun only recognises
again) with seeds 1..N; the tree of each part is compiled (cached) for the default rig. For
each part and bin height the report pools every scene: AR (MSSD, MSPD, VSD) over the
instances at least 0.5 visible, ADD(-S) recall, the representative attitude right (after the
verification, and as the tree's classification gave it) for detections from instances at
least 0.7 visible, the share of the 5 most confident detections per scene that are correct
(MSSD under 0.1 of the diameter against the instance their region came from; and of the 5
best by the verification score alone, ``check_score``, without the runner-up), and the
seconds to recognise every candidate region (maps apart), and where the targets were found or
lost (``sim.score.OUTCOMES``: found, wrong pose, not read, outside the binary map's regions,
not tried). Writes
``benchmarks/results/recognize.json`` and ``.md`` with the machine named.
"""

import argparse
import logging
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scenes.library import builtin_names, load_part  # noqa: E402
from scenes.recipe import BinSpec, PartCount, RigSpec, SceneRecipe  # noqa: E402

from benchmarks.machine import machine, write_results  # noqa: E402
from sim.score import outcomes_text, pool_scores  # noqa: E402

TOP = 5


def scene_for(work, name, height, seed, count):
    from sim.scene_folder import load_scene, render_scene, write_scene
    from scenes.errors import InputError

    folder = Path(work) / f"{name}-h{int(round(height * 1000))}-n{count}-s{seed}"
    try:
        return folder, load_scene(folder)
    except InputError:
        pass
    recipe = SceneRecipe(parts=(PartCount(name, count),), seed=seed, bin=BinSpec(inner_size=(0.30, 0.20, height)))
    t0 = time.perf_counter()
    scene = render_scene(recipe, "default")
    logging.info("rendered %s in %.1f s", folder.name, time.perf_counter() - t0)
    write_scene(scene, folder)
    return folder, load_scene(folder)


def run(names, scenes, count, heights, verify, work, ppf_bins=(), ppf_scenes=0, bin_scenes=None, workers=None):
    from sim.score import poses_document, score_scene
    from tree.apparent import Sensor
    from tree.compile import cached_tree
    from vision.maps import compute_maps
    from vision.recognize import recognize

    sensor = Sensor.from_rig(RigSpec())
    rows = []
    for name in names:
        part = load_part(name)
        tree, _ = cached_tree(part, sensor)
        for height in heights:
            per = {"targets": 0, "ar": [], "add": 0.0, "adds": 0.0, "attitude": [], "tree_attitude": [],
                   "seconds": [], "maps_seconds": [], "detections": 0, "ambiguous": 0, "kept_tree": 0,
                   "ppf": [], "ppf_seconds": [], "scores": []}
            n_scenes = (bin_scenes or {}).get(height, scenes)
            for seed in range(1, n_scenes + 1):
                folder, scene = scene_for(work, name, height, seed, count)
                t0 = time.perf_counter()
                maps = compute_maps(scene.images, scene.cameras, scene.lights, scene.recipe.bin)
                t_maps = time.perf_counter() - t0
                rec = recognize(maps, scene.cameras[0], tree, part, scene.recipe.bin, verify_mode=verify,
                                workers=workers)
                doc = poses_document(rec, folder, scene, tree, maps.labels, strategy="height")
                s = score_scene(scene, doc, {name: part}, trees={name: tree})
                row = s["parts"][name]["visible>=0.5"]
                n = row.get("targets", 0)
                if n:
                    per["targets"] += n
                    per["ar"].append((n, row["AR"], row["AR_MSSD"], row["AR_MSPD"], row["AR_VSD"]))
                    per["add"] += n * row["ADD_recall"]
                    per["adds"] += n * row["ADD-S_recall"]
                per["scores"].append(s)
                dets = [d for d in s["detections"] if d.get("source_instance") is not None]
                per["attitude"] += [d["attitude_right"] for d in dets if d["visible_fraction"] >= 0.7]
                per["tree_attitude"] += [d["tree_attitude_right"] for d in dets if d["visible_fraction"] >= 0.7]
                if height in ppf_bins and seed <= ppf_scenes:
                    from benchmarks.ppf import ppf_poses

                    dets, secs = ppf_poses(scene, part, maps.depth)
                    base = score_scene(scene, {"camera": "cam0", "detections": dets}, {name: part})
                    b = base["parts"][name]["visible>=0.5"]
                    if b.get("targets"):
                        per["ppf"].append((b["targets"], b["AR"]))
                    per["ppf_seconds"].append(secs)
                    logging.info("%s h=%.2f seed %d: PPF AR %.3f, %.1f s", name, height, seed,
                                 b.get("AR", float("nan")), secs)
                per["seconds"].append(rec.seconds)
                per["maps_seconds"].append(t_maps)
                per["detections"] += len(rec.detections)
                per["ambiguous"] += sum(d.ambiguous for d in rec.detections)
                per["kept_tree"] += sum(next((t.get("kept_tree", True) for t in d.trace if t.get("step") ==
                                              "verification"), True) for d in rec.detections)
                logging.info("%s h=%.2f seed %d: AR %.3f over %d targets, %d detections, %.1f s", name, height, seed,
                             row.get("AR", float("nan")), n, len(rec.detections), rec.seconds)

            def pooled(k):
                return sum(r[0] * r[k] for r in per["ar"]) / per["targets"] if per["targets"] else None

            def share(xs):
                return sum(xs) / len(xs) if xs else None

            pooled_scores = pool_scores(per["scores"], name, top=TOP)

            rows.append({"part": name, "bin_height_m": height, "scenes": n_scenes, "parts_per_scene": count,
                         "targets": per["targets"], "AR": pooled(1), "AR_MSSD": pooled(2), "AR_MSPD": pooled(3),
                         "AR_VSD": pooled(4),
                         "ADD_recall": per["add"] / per["targets"] if per["targets"] else None,
                         "ADD-S_recall": per["adds"] / per["targets"] if per["targets"] else None,
                         "attitude_right_visible_0.7": share(per["attitude"]), "attitude_count": len(per["attitude"]),
                         "tree_attitude_right_visible_0.7": share(per["tree_attitude"]),
                         **{k: pooled_scores[k] for k in (f"top{TOP}_correct", f"top{TOP}_correct_by_check",
                                                           "outcomes")},
                         "detections": per["detections"],
                         "ambiguous": per["ambiguous"], "kept_tree": per["kept_tree"],
                         "seconds_mean": sum(per["seconds"]) / len(per["seconds"]),
                         "seconds_max": max(per["seconds"]),
                         "maps_seconds_mean": sum(per["maps_seconds"]) / len(per["maps_seconds"]),
                         "ppf_scenes": len(per["ppf_seconds"]),
                         "ppf_AR": (sum(n * a for n, a in per["ppf"]) / sum(n for n, _ in per["ppf"])
                                    if per["ppf"] else None),
                         "ppf_seconds_mean": (sum(per["ppf_seconds"]) / len(per["ppf_seconds"])
                                              if per["ppf_seconds"] else None)})
            logging.info("%s", rows[-1])
    return rows


def report(res):
    m = res["machine"]

    def f(x, fmt=".3f"):
        return "-" if x is None else format(x, fmt)

    lines = ["# Recognition benchmark", "",
             f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, mitsuba {m['mitsuba']}, {m['system']}.",
             f"Scenes of {res['settings']['count']} parts, as many per part and bin as the table says (seeds 1..N), "
             "default quality (640x480, 64 spp), the default rig (lights 40 deg from "
             f"the vertical); bin 0.30 x 0.20 m at the heights listed (0.15 m is the default). Verification: "
             f"`{res['settings']['verify']}`. AR and ADD(-S) over the instances at least 0.5 visible (pooled over the "
             "scenes); attitude right over the detections from instances at least 0.7 visible (after the "
             "verification / the tree's classification alone); top-5: the share of each scene's 5 best-scored "
             "detections that are correct (MSSD < 0.1 diameter), by confidence (by the verification's score "
             "alone, without its runner-up); targets by outcome (visible >= 0.5): a detection "
             "from its region correct, only wrong ones, a region of it read and refused, under a tenth of its "
             "visible pixels in the binary map's regions, or in regions none of which was read as its own "
             "(merged with a neighbour's, too small, explained by another detection, taken for the bin); "
             "time: recognising every candidate region, the "
             "maps apart, one scene at a time with "
             f"{res['settings'].get('workers', 1)} verification worker(s)." +
             (f" Run as {res['settings']['parallel']}." if res["settings"].get("parallel") else ""),
             "",
             "| part | bin m | scenes | targets | AR | AR MSSD | AR MSPD | AR VSD | ADD | ADD-S | "
             "attitude right (tree) | "
             "top-5 correct (by the verification score alone) | "
             "targets found / wrong pose / not read / outside regions / not tried | "
             "detections (kept the tree's answer) | recognition s mean / max | maps s | "
             "PPF baseline AR (scenes) | PPF s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        lines.append(
            f"| {r['part']} | {r['bin_height_m']:.2f} | {r['scenes']} | {r['targets']} | {f(r['AR'])} | "
            f"{f(r['AR_MSSD'])} | "
            f"{f(r['AR_MSPD'])} | {f(r['AR_VSD'])} | {f(r['ADD_recall'])} | {f(r['ADD-S_recall'])} | "
            f"{f(r['attitude_right_visible_0.7'], '.0%')} ({f(r['tree_attitude_right_visible_0.7'], '.0%')}) of "
            f"{r['attitude_count']} | {f(r['top5_correct'], '.0%')} ({f(r.get('top5_correct_by_check'), '.0%')}) | "
            f"{outcomes_text(r.get('outcomes'))} | "
            f"{r['detections']} ({r['kept_tree']}) | "
            f"{r['seconds_mean']:.1f} / {r['seconds_max']:.1f} | {r['maps_seconds_mean']:.1f} | "
            f"{f(r['ppf_AR'])} ({r['ppf_scenes']}) | {f(r['ppf_seconds_mean'], '.0f')} |")
    lines += ["", "Targets (issue 6): AR >= 0.75 (visible >= 0.5); attitude >= 95% right (visible >= 0.7); top-5 >= "
              "95% correct; <= 2 s per scene. The point-pair-feature baseline (OpenCV contrib's `ppf_match_3d`, "
              "Drost et al. 2010, `benchmarks/ppf.py`) runs on the same stereo depth with the bin cut away by the "
              "calibration; its time includes training on the CAD model for each scene."]
    rows = res["rows"]

    def met(key, bound, above=True):
        vals = [r[key] for r in rows if r[key] is not None]
        ok = [v >= bound if above else v <= bound for v in vals]
        return f"{sum(ok)} of {len(ok)} rows"

    lines += ["", "Met in this run: AR " + met("AR", 0.75) + "; attitude " + met("attitude_right_visible_0.7", 0.95)
              + "; top-5 " + met("top5_correct", 0.95) + "; time " + met("seconds_mean", 2.0, above=False) + "."]
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=list(builtin_names()))
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--count", type=int, default=30)
    ap.add_argument("--bins", nargs="+", type=float, default=[0.15])
    ap.add_argument("--verify", default="sweep", choices=("none", "attitude", "all", "sweep"))
    ap.add_argument("--ppf-bins", nargs="*", type=float, default=[],
                    help="run the point-pair-feature baseline (needs .venv-ppf) on the scenes of these bin heights")
    ap.add_argument("--ppf-scenes", type=int, default=1, help="... on this many of their scenes")
    ap.add_argument("--bin-scenes", nargs="*", default=[], metavar="HEIGHT=N",
                    help="this many scenes for the bin of this height (default: --scenes)")
    ap.add_argument("--workers", type=int, default=None, help="verification processes (default: one per core)")
    ap.add_argument("--work", default=str(Path.home() / ".cache" / "binpick" / "bench-scenes"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    bin_scenes = {}
    for item in args.bin_scenes:
        try:
            h, n = item.split("=")
            bin_scenes[float(h)] = int(n)
        except ValueError:
            ap.error(f"--bin-scenes: {item!r}; expected HEIGHT=N, e.g. 0.15=3")
    from vision.workers import processes

    processes(args.workers)  # a bad count fails before any scene is rendered
    rows = run(args.parts, args.scenes, args.count, args.bins, args.verify, args.work, args.ppf_bins, args.ppf_scenes,
               bin_scenes, args.workers)
    res = {"machine": machine("mitsuba", "opencv-python-headless"),
           "settings": {"scenes": args.scenes, "bin_scenes": bin_scenes, "count": args.count, "bins": args.bins,
                        "verify": args.verify, "workers": processes(args.workers),
                        "ppf_bins": args.ppf_bins, "ppf_scenes": args.ppf_scenes},
           "rows": rows}
    write_results(args.out, "recognize", res, report)


if __name__ == "__main__":
    main()
