"""``binpick``: one command, one subcommand per job.

Conventions every subcommand keeps: ``--part NAME|FILE`` with ``--units mm|m`` for mesh
files, ``--count N``, ``--seed S``, ``--out PATH``; exit status 0 on success, 1 when the
job ran but failed its own checks, 2 on bad input with a one-line message (never a
traceback for a user error), 3 on an internal error (one line; ``-v`` shows the traceback).
"""

import argparse
import logging
import signal
import sys
import time

from scenes.errors import InputError, MissingDependencyError

log = logging.getLogger("binpick")

from binpick.bench_cli import add_bench_parser
from binpick.common import (EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERNAL, EXIT_OK, out_file,  # noqa: F401
                            recipe_from_args, text_table)
from binpick.dataset_cli import add_dataset_parser
from binpick.picking import POLICIES, cmd_pick
from binpick.recognition_cli import cmd_accuracy, cmd_export_bop, cmd_recognize, cmd_score


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line and exits with status 2."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _int_at_least(minimum, what):
    """argparse type: an integer >= ``minimum``; ``what`` names it in the error."""

    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value} is not {what}")
        return value

    return parse


def _number_in(low, high, outside):
    """argparse type: a number from ``low`` to ``high``; ``outside`` says what one beyond is."""

    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value:g} {outside}")
        return value

    return parse


_fraction = _number_in(0.0, 1.0, "is not from 0 to 1")
_density = _number_in(100.0, 25000.0, "is outside 100-25000 kg/m^3")


def _add_part_args(parser, *, default_part=True):
    from scenes.library import DEFAULT_PART
    from scenes.part import DEFAULT_DENSITY

    parser.add_argument("--part", default=DEFAULT_PART if default_part else None, metavar="NAME|FILE",
                        help=f"built-in part name or mesh file (default: {DEFAULT_PART})" if default_part
                        else "also show this built-in part or mesh file")
    parser.add_argument("--units", choices=("mm", "m"), default="mm", help="unit of a mesh file (default: mm)")
    parser.add_argument("--density", type=_density, default=DEFAULT_DENSITY, metavar="KG_M3",
                        help=f"material density in kg/m^3 (default: {DEFAULT_DENSITY:g}, aluminium)")


def build_parser():
    parser = _Parser(prog="binpick", description="Physics-simulated bin-picking test bench.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress (INFO)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("parts", help="table of the built-in parts",
                       description="List the built-in parts: size, CAD faces, symmetry, volume, mass.")
    _add_part_args(p, default_part=False)
    p.set_defaults(func=cmd_parts)

    p = sub.add_parser("drop", help="drop parts into a bin (physics only)",
                       description="Drop parts into the bin until the pile settles; write the recipe, the "
                                   "ground-truth poses and a preview picture into --out.")
    _add_scene_args(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.set_defaults(func=cmd_drop)

    p = sub.add_parser("scene", help="drop and render a scene: 2 cameras x 3 lights, with ground truth",
                       description="Drop parts into the bin and render the pile as the bench's sensor sees it: "
                                   "two calibrated cameras, each under each of three light sources in turn, "
                                   "path traced with Mitsuba 3, plus exact per-pixel ground truth and a contact "
                                   "sheet, into the scene folder --out.")
    _add_scene_args(p)
    p.add_argument("--quality", choices=("preview", "fast", "default", "high"), default="default",
                   help="preview: 160x120, 16 spp; fast: 640x480, 36 spp; default: 640x480, 64 spp; "
                        "high: 1280x960, 256 spp, depth 4 (default: default)")
    p.add_argument("--out", required=True, metavar="DIR", help="scene folder to write")
    p.set_defaults(func=cmd_scene)

    p = sub.add_parser("maps", help="compute the vision input maps of a scene and score them",
                       description="Compute the needle, binary, region, edge and depth maps of a scene folder from "
                                   "its images and calibration, score them against its ground truth, and draw them.")
    p.add_argument("scene", metavar="SCENE_DIR", help="a scene folder written by binpick scene")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the maps, scores and pictures")
    p.set_defaults(func=cmd_maps)

    p = sub.add_parser("compile", help="compile a part's interpretation tree for the sensor",
                       description="Compile, from the CAD part alone, the interpretation tree the recognizer applies: "
                                   "apparent shapes from the 60 dome directions under the rig's lights, shape groups, "
                                   "representative attitudes, work models from synthetic maps with the bench's noise, "
                                   "and measured rule adoption. Cached by part, rig and settings.")
    _add_part_args(p)
    p.add_argument("--recipe", metavar="FILE|NAME", help="take the light rig from this scene recipe (default: the "
                                                           "default rig)")
    p.add_argument("--quality", choices=("preview", "fast", "default", "high"), default="default",
                   help="the scenes' quality preset, which sets the sensor's pixel (default: default)")
    p.add_argument("--samples", type=_int_at_least(2, "at least 2"), default=24,
                   help="noisy observations per attitude (default: 24)")
    p.add_argument("--seed", type=_int_at_least(0, "a seed >= 0"), default=0, help="random seed (default: 0)")
    p.add_argument("--no-cache", action="store_true", help="compile even when a cached tree exists")
    p.add_argument("--figures", metavar="DIR", help="also draw Fig. 1c, 1d, 1f and Fig. 2 into this folder")
    p.add_argument("--out", required=True, metavar="TREE.json", help="tree file to write")
    p.set_defaults(func=cmd_compile)

    p = sub.add_parser("recognize", help="recognise parts in a scene with a compiled tree",
                       description="Compute the scene's maps from its images and calibration only, apply the "
                                   "interpretation tree to its target regions (highest or largest first), verify "
                                   "each answer against the depth and needle maps, and write the 6D poses with a "
                                   "confidence, the trace through the tree and the obstacles around each part.")
    p.add_argument("scene", metavar="SCENE_DIR", help="a scene folder written by binpick scene")
    p.add_argument("--tree", required=True, metavar="TREE.json", help="the part's tree (binpick compile)")
    p.add_argument("--strategy", choices=("height", "area"), default="height",
                   help="order of the target regions: highest or largest first (default: height)")
    p.add_argument("--targets", type=_int_at_least(1, "a positive integer"), default=None,
                   help="try at most this many target regions (default: all)")
    p.add_argument("--verify", choices=("none", "attitude", "all", "sweep"), default="sweep",
                   help="what the depth, needle and edge maps choose among: nothing (the tree's answer), the "
                        "candidates of the tree's attitude, of every attitude that looks alike, or those plus every "
                        "work region of every attitude turned about the region's normal (default: sweep)")
    p.add_argument("--workers", type=_int_at_least(1, "a positive integer"), default=None,
                   help="processes that verify the hypotheses (default: one per core; the poses do not depend on it)")
    p.add_argument("--min-score", type=_fraction, default=None, metavar="SCORE",
                   help="a verified pose scored lower is reported as a region not read, with its score (default: "
                        "vision.recognize.MIN_SCORE, 0.05; 0 reports every region read)")
    p.add_argument("--out", required=True, metavar="POSES.json", help="poses file to write")
    p.set_defaults(func=cmd_recognize)

    p = sub.add_parser("score", help="score poses against a scene's ground truth (BOP metrics)",
                       description="Match the poses to the ground-truth instances as BOP does and report MSSD, "
                                   "MSPD and VSD average recall, ADD and ADD-S recall, and per detection the "
                                   "attitude, rotation and translation errors against the instance it came from.")
    p.add_argument("scene", metavar="SCENE_DIR", help="a scene folder written by binpick scene")
    p.add_argument("--poses", required=True, metavar="POSES.json", help="poses file (binpick recognize)")
    p.add_argument("--tree", action="append", default=[], metavar="TREE.json",
                   help="a part's tree, for the attitude diagnostics (repeatable)")
    p.add_argument("--min-visible", type=float, default=0.1, metavar="FRACTION",
                   help="the instances at least this visible are the targets (default: 0.1, as BOP)")
    p.add_argument("--out", metavar="SCORES.json", help="also write every number to this file")
    p.add_argument("--figure", metavar="PNG", help="also draw the detections over camera 0's image: each predicted "
                                                   "silhouette green where right (MSSD < 0.1 diameter), red where not")
    p.set_defaults(func=cmd_score)

    p = sub.add_parser("export-bop", help="write scenes (and poses) in the BOP dataset layout",
                       description="Write scene folders as a BOP dataset (mm, models/ with models_info.json and "
                                   "symmetries, test/<scene>/ with scene_gt.json, scene_camera.json, "
                                   "scene_gt_info.json, grey and depth images and visible masks) and, with --poses, "
                                   "the results as a BOP CSV, so bop_toolkit and other methods can be run on them.")
    p.add_argument("scenes", nargs="+", metavar="SCENE_DIR", help="scene folders written by binpick scene")
    p.add_argument("--poses", action="append", default=[], metavar="POSES.json",
                   help="a poses file of one of the scenes (binpick recognize), repeatable")
    p.add_argument("--out", required=True, metavar="DIR", help="the BOP dataset folder to write")
    p.set_defaults(func=cmd_export_bop)

    p = sub.add_parser("accuracy", help="run the CI accuracy set and compare it with its baseline",
                       description="Render (or read back from --work) the small fixed accuracy set, recognise and "
                                   "score it, and compare every number with the committed baseline; exit 1 when a "
                                   "part's AR dropped by more than the tolerance. --refresh rewrites the baseline.")
    p.add_argument("--work", metavar="DIR", help="keep the set's scenes in this folder (default: a temporary one)")
    p.add_argument("--refresh", action="store_true", help="write this run's numbers as the new baseline")
    p.add_argument("--baseline", metavar="FILE", help="the baseline file (default: tests/data/accuracy_baseline.json "
                                                      "of the checkout)")
    p.set_defaults(func=cmd_accuracy)
    p = sub.add_parser("pick", help="clear bins in the Gymnasium env with a policy and score the picks",
                       description="Drop --bins bins (reset seeds --seed, --seed + 1, ...) and clear each with a "
                                   "policy in binpick/BinPick-v0, one simulated pick per step: vision (the recognizer on the "
                                   "sensor's images), oracle (ground truth) or random. Prints the success rate, the "
                                   "clearance, the picks per simulated hour and the failure reasons.")
    _add_scene_args(p)
    p.add_argument("--policy", choices=POLICIES, default="oracle", help="(default: oracle)")
    p.add_argument("--gripper", choices=("suction", "parallel_jaw"), default="suction", help="(default: suction)")
    p.add_argument("--bins", type=_int_at_least(1, "a positive integer"), default=1, help="bins to clear (default: 1)")
    p.add_argument("--quality", choices=("preview", "fast", "default", "high"), default="fast",
                   help="the vision policy's images (default: fast)")
    p.add_argument("--out", metavar="FILE", help="also write the numbers as JSON")
    p.set_defaults(func=cmd_pick)
    add_dataset_parser(sub)
    add_bench_parser(sub, _int_at_least)
    return parser


def _add_scene_args(p):
    _add_part_args(p)
    p.add_argument("--count", type=_int_at_least(1, "a positive integer"), default=20, help="number of parts (default: 20)")
    p.add_argument("--seed", type=_int_at_least(0, "a seed >= 0"), default=0, help="random seed (default: 0)")
    p.add_argument("--recipe", metavar="FILE|NAME",
                   help="scene recipe JSON file or built-in recipe name, e.g. mixed (overrides --part/--count/--seed)")


def main(argv=None):
    # a scheduler's SIGTERM unwinds like Ctrl-C, so staged output is cleaned up
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        return _run(argv)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _terminated(signum, frame):
    raise KeyboardInterrupt


def _run(argv):
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("scenes.decompose").setLevel(logging.INFO)  # a first decomposition is slow: say so
    try:
        return args.func(args)
    except InputError as exc:
        print(f"binpick {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MissingDependencyError as exc:
        print(f"binpick {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except OSError as exc:  # a file we could not read or write: name it
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"binpick {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # a bug: one line, the traceback with -v
        if args.verbose:
            raise
        print(f"binpick {args.command}: internal error: {type(exc).__name__}: {exc} "
              "(run with -v for the traceback, and please report it)".replace("\n", " "), file=sys.stderr)
        return EXIT_INTERNAL
    except KeyboardInterrupt:
        print(f"binpick {args.command}: interrupted; nothing half-written was left in place", file=sys.stderr)
        return 130


def cmd_parts(args):
    from scenes.library import builtin_names, describe, load_part

    rows = [(load_part(n, density=args.density), describe(n)) for n in builtin_names()]
    if args.part:
        part = load_part(args.part, units=args.units, density=args.density)
        rows.append((part, part.source))
    header = ("name", "size mm (x y z)", "faces", "symmetry", "volume cm3", "mass g", "description")
    table = []
    for part, text in rows:
        kinds = part.face_kind_counts()
        faces = f"{len(part.faces)} (" + ", ".join(f"{v} {k}" for k, v in kinds.items()) + ")"
        size = " x ".join(f"{v:.1f}" for v in part.extents_mm)
        table.append((part.name, size, faces, part.symmetry.label, f"{part.volume * 1e6:.2f}",
                      f"{part.mass * 1e3:.1f}", text))
    print(text_table(header, table))
    return EXIT_OK


def cmd_drop(args):
    from scenes.files import atomic_write_json, atomic_write_text, staged_output_dir
    from scenes.library import load_part
    from sim.drop import drop, rebuild
    from sim.preview import render_preview, write_png

    recipe = recipe_from_args(args)
    parts = {pc.part: load_part(pc.part, units=pc.units, density=pc.density) for pc in recipe.parts}
    t0 = time.perf_counter()
    with staged_output_dir(args.out, owned=DROP_FILES) as stage:
        result = drop(recipe, parts=parts)
        atomic_write_text(stage / "recipe.json", recipe.to_json())
        physics, _ = rebuild(result, parts)
        with physics:
            write_png(stage / "preview.png", render_preview(physics, recipe.bin))
        atomic_write_json(stage / "poses.json", {
            "recipe": recipe.to_dict(),
            "parts": {name: part.summary() for name, part in parts.items()},
            **result.ground_truth(),
        })
    checks = result.ground_truth()["checks"]
    print(f"dropped {len(result.instances)} parts (seed {recipe.seed}, attempt {result.attempt}): "
          f"settled={checks['settled']} inside={checks['all_inside']} "
          f"max penetration {checks['max_penetration_m'] * 1e3:.2f} mm, "
          f"{checks['sim_time_s']:.2f} s simulated in {time.perf_counter() - t0:.2f} s")
    print(f"wrote {args.out}/recipe.json, poses.json, preview.png")
    if not result.ok:
        print("binpick drop: the pile failed its checks on every attempt: " + "; ".join(result.failures),
              file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


MAPS_FILES = ("maps.npz", "regions.json", "maps.png", "needles.png", "metrics.json")  # metrics.json last


def cmd_maps(args):
    import io

    import numpy as np

    from scenes.files import atomic_write_bytes, atomic_write_json, staged_output_dir
    from sim.contact_sheet import exposure, tone_map
    from sim.preview import encode_png
    from sim.scene_folder import load_scene
    from vision.evaluate import evaluate_maps
    from vision.figures import maps_sheet, needle_picture
    from vision.maps import compute_maps

    scene = load_scene(args.scene)
    with staged_output_dir(args.out, owned=MAPS_FILES) as stage:
        t0 = time.perf_counter()
        maps = compute_maps(scene.images, scene.cameras, scene.lights, scene.recipe.bin)
        seconds = time.perf_counter() - t0
        metrics = evaluate_maps(maps, scene.truths, scene.instances, camera=scene.cameras[0], bin_spec=scene.recipe.bin)
        buf = io.BytesIO()
        np.savez_compressed(buf, **{f"cam{c}_{k}": getattr(n, k) for c, n in enumerate(maps.needles)
                                    for k in ("normals", "albedo", "solved")},
                            labels=maps.labels, edges=maps.edges.edges, edge_direction=maps.edges.direction,
                            edge_strength=maps.edges.strength, depth=maps.depth)
        atomic_write_bytes(stage / "maps.npz", buf.getvalue())
        atomic_write_json(stage / "regions.json", {"regions": [{
            "label": r.label, "area": r.area, "centroid": r.centroid.tolist(), "moments": r.moments.tolist(),
            "major_axis": r.major_axis, "elongation": r.elongation, "mean_normal": r.mean_normal.tolist(),
            "bbox": list(r.bbox)} for r in maps.regions]})
        atomic_write_bytes(stage / "maps.png", encode_png(maps_sheet(scene.images[0], maps, scene.truths[0])))
        shown = tone_map(np.mean(scene.images[0], axis=0), exposure(scene.images[0]))
        atomic_write_bytes(stage / "needles.png", encode_png(needle_picture(maps.needles[0].normals,
                                                                            maps.needles[0].solved, shown)))
        atomic_write_json(stage / "metrics.json", {"scene": str(args.scene), "seconds": seconds, **metrics})
    n, d, r, e = metrics["needle"][0], metrics["depth"], metrics["regions"], metrics["edges"]
    def num(x, fmt):
        return "n/a" if x is None else format(x, fmt)

    print(f"maps of {args.scene} in {seconds:.2f} s (camera 0):")
    print(f"  needle map (part pixels): error median {num(n['error_deg_parts']['median'], '.2f')} deg over "
          f"{n['error_deg_parts']['count']} solved; solved {num(n['solved_of_lit3_parts'], '.1%')} of those lit by "
          f"all three lights (which are {num(n['lit3_of_parts'], '.1%')} of the part pixels); "
          f"{num(n['solved_not_lit3_parts'], '.1%')} of the solved lie in a shadow")
    det, vis = r["detectable"], r["visible"]
    print(f"  regions: {r['count']}; of {r['candidates']} instances (visible >= 0.5), matched at IoU >= 0.8: "
          f"{num(det['matched_fraction'], '.0%')} against their pixels lit by all three lights, "
          f"{num(vis['matched_fraction'], '.0%')} against all their visible pixels; "
          f"{num(r['matched_fraction_of_detectable_candidates'], '.0%')} of the {r['detectable_candidates']} "
          f"at least half lit by all three")
    print(f"  edges: recall {num(e['recall'], '.2f')}, precision {num(e['precision'], '.2f')} (within 2 px)")
    print(f"  depth: error median {num(d['error_mm_solved_parts']['median'], '.2f')} mm over "
          f"{num(d['coverage_of_solved_parts'], '.1%')} of solved part pixels; "
          f"{num(d['error_mm_parts']['median'], '.2f')} mm over {num(d['coverage_of_parts'], '.1%')} of all part pixels; "
          f"{num(d['error_mm_solved_in_bin']['median'], '.2f')} mm over {num(d['coverage_of_solved_in_bin'], '.1%')} "
          "of the solved pixels in the bin")
    print(f"wrote {args.out}/ ({', '.join(MAPS_FILES)})")
    return EXIT_OK


FIGURE_FILES = ("fig1c-apparent-shapes.png", "fig1d-shape-groups.png", "fig1f-representatives.png",
                "fig2-tree.png")


def cmd_compile(args):
    from scenes.files import atomic_write_bytes, staged_output_dir
    from scenes.library import load_part
    from sim.preview import encode_png
    from tree.apparent import Sensor
    from tree.compile import cached_tree
    from tree.tree_file import save_tree

    out = out_file(args.out, "tree")
    from scenes.files import check_output_dir
    from scenes.recipe import RigSpec, SceneRecipe

    if args.figures:
        check_output_dir(args.figures, owned=FIGURE_FILES)  # before the long work
    part = load_part(args.part, units=args.units, density=args.density)
    sensor = Sensor.from_rig(SceneRecipe.load(args.recipe).rig if args.recipe else RigSpec(), args.quality)
    t0 = time.perf_counter()
    tree, cached = cached_tree(part, sensor, cache=not args.no_cache, samples=args.samples, seed=args.seed,
                               progress=lambda text: log.info("%s", text))
    seconds = time.perf_counter() - t0
    if args.figures:
        from tree.apparent import Viewer, apparent_shapes
        from tree.dome import dodecahedral_dome
        from tree.figures import apparent_shapes_sheet, dome_sheet, representatives_sheet, tree_sheet
        from tree.groups import shape_groups

        viewer = Viewer(part, sensor)
        dome = dodecahedral_dome()
        views = [viewer.view(d) for d in dome.centres]
        groups = shape_groups(part, apparent_shapes(part, sensor, dome.centres, viewer=viewer), viewer)
        pictures = (apparent_shapes_sheet(views, groups), dome_sheet(dome, groups),
                    representatives_sheet(viewer, groups), tree_sheet(tree.root, attitudes=tree.attitudes))
        with staged_output_dir(args.figures, owned=FIGURE_FILES) as stage:
            for name, picture in zip(FIGURE_FILES, pictures):
                atomic_write_bytes(stage / name, encode_png(picture))
    save_tree(tree, out)
    st = tree.stats
    print(f"tree of {part.name} ({'from the cache' if cached else f'compiled in {seconds:.1f} s'}): "
          f"{st['shape_groups']} shape groups, {st['attitudes']} representative attitudes in {st['classes']} "
          f"classes, depth {st['depth']}, "
          f"rules {', '.join(st['rules_adopted']) or 'none'}")
    chosen = [f"S{a.group + 1} {a.determination['choice']}" for a in tree.attitudes if a.determination.get("choice")]
    print(f"  choice among the candidates adopted for {'; '.join(chosen) if chosen else 'no attitude'}")
    for group in st["ambiguous"]:
        print(f"  not separable: {' '.join(f'S{a + 1}' for a in group)} (beyond the scope of the method)")
    print(f"wrote {out}" + (f" and {args.figures}/ ({', '.join(FIGURE_FILES)})" if args.figures else ""))
    return EXIT_OK


DROP_FILES = ("recipe.json", "preview.png", "poses.json")  # poses.json last: it marks a complete output


def cmd_scene(args):
    from scenes.files import staged_output_dir
    from scenes.library import load_part
    from sim.backend import mitsuba
    from sim.scene_folder import SCENE_FILES, render_scene, write_scene_files

    recipe = recipe_from_args(args)
    _, variant = mitsuba()  # a bad backend is reported before any long work
    t0 = time.perf_counter()
    steps = iter(range(1, 100))

    def progress(text):
        print(f"[{next(steps)}/8 {time.perf_counter() - t0:5.1f} s] {text}", file=sys.stderr, flush=True)

    # staged first: an --out that cannot be written fails before minutes of rendering
    with staged_output_dir(args.out, owned=SCENE_FILES) as stage:
        parts = {pc.part: load_part(pc.part, units=pc.units, density=pc.density) for pc in recipe.parts}
        scene = render_scene(recipe, args.quality, parts=parts, progress=progress)
        write_scene_files(scene, stage)
    q = scene.quality
    seen = sum(1 for i in scene.instances if i.visible_fraction[0] > 0)
    print(f"rendered {len(scene.instances)} parts ({seen} seen by cam0), 2 cameras x 3 lights at {q.name} "
          f"({q.width}x{q.height}, {q.spp} spp, depth {q.max_depth}, {variant}) in {time.perf_counter() - t0:.1f} s")
    print(f"wrote {args.out}/ (scene.json, images cam*_light*.npy, ground truth, contact_sheet.png)")
    if not scene.ok:
        print("binpick scene: the pile failed its checks on every attempt: " + "; ".join(scene.drop["checks"]["failures"]),
              file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
