"""``binpick dataset``: many scenes of one recipe into one resumable folder
(:mod:`sim.dataset`); :func:`add_dataset_parser` registers it in :mod:`binpick.cli`."""

import argparse
import sys
from pathlib import Path

from binpick.common import EXIT_FAILED, EXIT_OK, recipe_from_args


def add_dataset_parser(sub):
    """Add the ``dataset`` subcommand to the subparsers ``sub`` of :func:`binpick.cli.build_parser`."""
    from binpick.cli import _add_scene_args, _int_at_least
    from sim.rig import QUALITIES

    p = sub.add_parser("dataset", help="render N scenes of a recipe into a resumable dataset folder",
                       description="Render scenes 0..N-1 of a recipe (scene k with seed recipe.seed + k) into "
                                   "DIR/scenes/000000/... (each a scene folder as binpick scene writes it), on a "
                                   "local process pool or a Ray cluster, with DIR/manifest.json recording what is "
                                   "complete. A rerun resumes: complete scenes are kept, the rest rendered again; "
                                   "another recipe or quality is refused.")
    _add_scene_args(p)
    p.add_argument("--scenes", type=_int_at_least(1, "a positive integer"), required=True, metavar="N",
                   help="scenes 0..N-1")
    p.add_argument("--quality", choices=tuple(QUALITIES), default="default", help="(default: default)")
    p.add_argument("--workers", type=_int_at_least(1, "a positive integer"), default=None, metavar="K",
                   help="scenes rendered at a time, each on cores/K threads (default: one per core, of the "
                        "Ray cluster with --ray)")
    p.add_argument("--ray", metavar="ADDRESS", type=_ray_address, default=None,
                   help="run the scenes on this Ray cluster ('local': start a local Ray instance); needs "
                        "pip install 'binpick[ray]'")
    p.add_argument("--bop", action="store_true",
                   help="also write the scenes in BOP layout into DIR/bop/ (one scene in memory at a time)")
    p.add_argument("--out", required=True, metavar="DIR", help="the dataset folder (new, or one to resume)")
    p.set_defaults(func=cmd_dataset)
    return p


def _ray_address(text):
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty address; expected host:port, ray://host:port or local")
    return text


def cmd_dataset(args):
    from binpick.progress import Progress
    from sim.dataset import build_dataset

    recipe = recipe_from_args(args)
    bar = None

    def progress(done, total, text):
        nonlocal bar
        if bar is None:
            if not total:
                return
            bar = Progress("dataset", total)
        if done > bar.done:
            bar.step(text, n=done - bar.done)
        else:
            bar.note(text)

    try:
        run = build_dataset(recipe, args.out, scenes=args.scenes, quality=args.quality, workers=args.workers,
                            ray=args.ray, bop=args.bop, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    threads = f"{run.threads} thread{'s' if run.threads > 1 else ''}"
    workers = f"{run.workers} {'Ray task' if args.ray else 'worker'}{'s' if run.workers > 1 else ''}"
    rate = (f"; rendering {run.render_seconds:.1f} s, {run.scenes_per_hour:.0f} scenes per hour ({workers} x "
            f"{threads}, {args.quality}, {run.variant})" if run.rendered else "")
    print(f"dataset {args.out}: {run.scenes} scenes, {run.rendered} rendered, {run.skipped} skipped (complete) in "
          f"{run.seconds:.1f} s{rate}" + (f"; BOP layout in {Path(args.out) / 'bop'}" if run.bop is not None else ""))
    if run.failed_piles:
        n = len(run.failed_piles)
        shown = ", ".join(f"{k:06d}" for k in run.failed_piles[:5]) + (" ..." if n > 5 else "")
        print(f"binpick dataset: {n} pile{'s' if n > 1 else ''} failed the drop's checks on every attempt "
              f"(written all the same): {shown}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
