"""The recognition and scoring subcommands of ``binpick`` (:mod:`binpick.cli` parses their
arguments): ``recognize``, ``score``, ``export-bop`` and ``accuracy``."""

import sys
import time
from pathlib import Path

from binpick.common import EXIT_FAILED, EXIT_OK, out_file
from scenes.errors import InputError


def cmd_recognize(args):
    from scenes.files import atomic_write_json
    from sim.scene_folder import load_scene
    from sim.score import poses_document
    from tree.apparent import Sensor
    from tree.tree_file import load_tree
    from vision.maps import compute_maps
    from vision.recognize import recognize

    out = out_file(args.out, "poses")
    scene = load_scene(args.scene)
    tree = load_tree(args.tree)
    parts = scene.parts()
    name = tree.part.get("name")
    match = [p for p in parts.values() if p.mesh_hash == tree.part.get("mesh_sha256")]
    if not match:
        raise InputError(f"--tree {args.tree}: compiled for part {name!r}, which scene {args.scene} does not hold "
                         f"(it holds {', '.join(sorted(parts))}); expected the tree of one of its parts")
    tree.check(match[0], Sensor.from_rig(scene.recipe.rig, scene.quality))
    t0 = time.perf_counter()
    maps = compute_maps(scene.images, scene.cameras, scene.lights, scene.recipe.bin)
    rec = recognize(maps, scene.cameras[0], tree, match[0], scene.recipe.bin, strategy=args.strategy,
                    limit=args.targets, verify_mode=args.verify,
                    workers=args.workers, **({} if args.min_score is None else {"min_score": args.min_score}))
    doc = poses_document(rec, args.scene, scene, tree, maps.labels, strategy=args.strategy)
    doc["maps_seconds"] = time.perf_counter() - t0 - rec.seconds
    atomic_write_json(out, doc)
    print(f"recognised {len(rec.detections)} {name} in {args.scene} ({len(rec.rejections)} regions not read, "
          f"{len(rec.bin_regions)} on the bin) in {time.perf_counter() - t0:.1f} s "
          f"(maps {doc['maps_seconds']:.1f} s, recognition {rec.seconds:.1f} s)")
    for d in rec.detections[:5]:
        t = d.T_cam_obj[:3, 3] * 1e3
        print(f"  region {d.region:3d}: S{d.attitude + 1}{' (ambiguous)' if d.ambiguous else ''} score {d.score:.2f} "
              f"(verified {d.checked:.2f}) at ({t[0]:.0f}, {t[1]:.0f}, {t[2]:.0f}) mm")
    print(f"wrote {out}")
    return EXIT_OK


def cmd_score(args):
    import json

    import numpy as np

    from scenes.files import atomic_write_json
    from sim.scene_folder import load_scene
    from sim.score import load_poses, outcomes_text, score_scene
    from tree.tree_file import load_tree

    if not 0.0 <= args.min_visible <= 1.0:
        raise InputError(f"--min-visible {args.min_visible}: expected a fraction from 0 to 1")
    out = out_file(args.out, "scores") if args.out else None
    figure = out_file(args.figure, "picture", "--figure") if args.figure else None
    scene = load_scene(args.scene)
    doc = load_poses(args.poses, args.scene)
    trees = {}
    for path in args.tree:
        t = load_tree(path)
        trees[t.part.get("name")] = t
    scores = score_scene(scene, doc, scene.parts(), trees=trees, min_visible=args.min_visible)
    for name, s in scores["parts"].items():
        for key, row in s.items():
            if not key.startswith("visible>="):
                continue
            if not row.get("targets"):
                print(f"{name} ({key[len('visible>='):]} visible): no targets")
                continue
            print(f"{name} ({key[len('visible>='):]} visible, {row['targets']} targets, {s['estimates']} estimates): "
                  f"AR {row['AR']:.3f} (MSSD {row['AR_MSSD']:.3f}, MSPD {row['AR_MSPD']:.3f}, "
                  f"VSD {row['AR_VSD']:.3f}); "
                  f"ADD {row['ADD_recall']:.3f}, ADD-S {row['ADD-S_recall']:.3f}; targets "
                  f"{outcomes_text(row['outcomes'], names=True)}")
    dets = [d for d in scores["detections"] if d.get("source_instance") is not None]
    if dets:
        right = [d["attitude_right"] for d in dets if "attitude_right" in d]
        print(f"per detection ({len(dets)} from a part): correct (MSSD < 0.1 diameter) "
              f"{sum(d['correct'] for d in dets)}; rotation error median "
              f"{float(np.median([d['rotation_error_deg'] for d in dets])):.1f} deg"
              + (f"; representative attitude right {sum(right)} of {len(right)}" if right else ""))
    if out:
        atomic_write_json(out, json.loads(json.dumps(scores, default=float)))
        print(f"wrote {out}")
    if figure:
        from scenes.files import atomic_write_bytes
        from sim.contact_sheet import exposure, label, tone_map
        from sim.preview import encode_png
        from sim.score import decode_mask, distance_image
        from vision.figures import recognition_picture

        cam, parts = scene.cameras[0], scene.parts()
        right = {d["detection"]: d.get("correct") for d in scores["detections"]}
        order = sorted(range(len(doc["detections"])), key=lambda k: -float(doc["detections"][k]["score"]))
        dets = [doc["detections"][k] for k in order]
        picture = recognition_picture(
            tone_map(scene.images[0].mean(axis=0), exposure(scene.images[0])),
            [distance_image(parts[d["part"]], np.asarray(d["T_cam_obj"]), cam) > 0 for d in dets],
            correct=[right.get(k) for k in order], scores=[float(d["score"]) for d in dets],
            fills=[decode_mask(d["region_pixels"], (cam.height, cam.width)) if d.get("region_pixels") else None
                   for d in dets])
        atomic_write_bytes(figure, encode_png(label(picture, f"{len(dets)} detections, best first: green right "
                                                             "(MSSD < 0.1 diameter), red wrong")))
        print(f"wrote {figure}")
    return EXIT_OK


def cmd_export_bop(args):
    from sim.bop import export_bop

    summary = export_bop(args.scenes, args.out, poses=args.poses)
    print(f"wrote {args.out}/: {len(args.scenes)} scenes, {len(summary['obj_ids'])} models "
          f"({', '.join(f'{k}={v}' for k, v in summary['obj_ids'].items())})"
          + (f", {summary['results']} results in the CSV" if args.poses else ""))
    return EXIT_OK


def cmd_accuracy(args):
    import json
    import tempfile

    from binpick.accuracy import TOLERANCE, baseline_path, compare, read_baseline, run_set
    from scenes.files import atomic_write_text

    def progress(text):
        print(f"  {text}", file=sys.stderr, flush=True)

    path = Path(args.baseline) if args.baseline else baseline_path()
    baseline = None if args.refresh else read_baseline(path)  # a bad baseline fails before minutes of work
    if args.refresh:
        out_file(path, "baseline", "--baseline")
    if args.work:
        if Path(args.work).exists() and not Path(args.work).is_dir():
            raise InputError(f"--work {args.work}: a file; expected a folder for the set's scenes")
        Path(args.work).mkdir(parents=True, exist_ok=True)
        now = run_set(args.work, progress=progress)
    else:
        with tempfile.TemporaryDirectory(prefix="binpick-accuracy-") as work:
            now = run_set(work, progress=progress)
    for name, r in now["parts"].items():
        ar = "n/a" if r["AR"] is None else f"{r['AR']:.3f}"
        print(f"{name}: AR {ar} over {r['targets']} targets; {r['correct']} of {r['detections']} detections "
              f"correct; attitude right {r['attitude_right']} (tree {r['tree_attitude_right']})")
    if args.refresh:
        now = {k: v for k, v in now.items() if k != "seconds"}
        atomic_write_text(path, json.dumps(now, indent=2, sort_keys=True) + "\n")
        print(f"wrote {path}")
        return EXIT_OK
    failures, changes = compare(now, baseline)
    for line in changes:
        print(f"  changed: {line}")
    if failures:
        print(f"binpick accuracy: AR dropped by more than {TOLERANCE}: " + "; ".join(failures), file=sys.stderr)
        return EXIT_FAILED
    print("no part's AR dropped by more than the tolerance" + (" (nothing changed)" if not changes else ""))
    return EXIT_OK
