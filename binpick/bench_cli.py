"""The ``binpick bench`` subcommand (:mod:`binpick.bench` runs it): its arguments, its
terminal summary, and ``--compare`` of two reports."""

from binpick.common import EXIT_OK

COMPARED = ("recognition", "picking", "timings")  # the report's sections of numbers
SKIPPED = ("steps", "episodes")  # lists per step / episode: not numbers to compare


def add_bench_parser(sub, int_at_least):
    from binpick.bench import TRAY, Settings
    from sim.rig import QUALITIES
    from vision.recognize import STRATEGIES
    from vision.verify import VERIFY_MODES

    d = Settings()
    p = sub.add_parser("bench", help="run the whole bench (scenes, maps, recognition, scores, picks) into a report",
                       description="Compile the tree, drop and render scenes, compute the maps, recognise and score "
                       "the parts, run the vision policy in the Gymnasium env, and write a report folder "
                       "(report.json, index.html with figures). With --compare, print what changed between two "
                       "reports instead.")
    p.add_argument("--part", nargs="+", default=list(d.parts), metavar="NAME|FILE",
                   help=f"built-in part names or mesh files, each its own scenes (default: {' '.join(d.parts)})")
    p.add_argument("--units", choices=("mm", "m"), default=d.units, help="unit of mesh files (default: mm)")
    p.add_argument("--scenes", type=int_at_least(1, "a positive integer"), default=d.scenes,
                   help=f"scenes per part (default: {d.scenes})")
    p.add_argument("--count", type=int_at_least(1, "a positive integer"), default=d.count,
                   help=f"parts per scene (default: {d.count})")
    p.add_argument("--seed", type=int_at_least(0, "a seed >= 0"), default=d.seed,
                   help=f"first scene's seed; the others follow (default: {d.seed})")
    p.add_argument("--quality", choices=tuple(QUALITIES), default=d.quality,
                   help=f"rendering of the scenes (default: {d.quality})")
    p.add_argument("--bin", nargs=3, type=float, default=list(TRAY), metavar=("W", "D", "H"),
                   help="bin inside, metres (default: the 0.30 x 0.20 x 0.08 tray)")
    p.add_argument("--verify", choices=VERIFY_MODES, default=d.verify, help=f"verification (default: {d.verify})")
    p.add_argument("--strategy", choices=STRATEGIES, default=d.strategy,
                   help=f"target order (default: {d.strategy})")
    p.add_argument("--picks", type=int_at_least(0, "an integer >= 0"), default=d.picks,
                   help=f"vision-policy pick attempts per part, 0 for none (default: {d.picks})")
    p.add_argument("--pick-quality", choices=tuple(QUALITIES), default=d.pick_quality,
                   help=f"rendering of the bin between picks (default: {d.pick_quality})")
    p.add_argument("--gripper", choices=("suction", "parallel_jaw"), default=d.gripper,
                   help=f"gripper of the picks (default: {d.gripper})")
    p.add_argument("--workers", type=int_at_least(1, "a positive integer"), default=None,
                   help="verification processes (default: one per core)")
    p.add_argument("--work", metavar="DIR", help="where the scenes are kept (default: the cache's bench-scenes)")
    p.add_argument("--no-figures", action="store_true", help="write report.json only")
    p.add_argument("--out", default="bench-report", metavar="DIR", help="report folder (default: bench-report)")
    p.add_argument("--compare", nargs=2, metavar=("A", "B"),
                   help="print what changed from report A to report B (report.json files or their folders)")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args):
    from binpick.bench import Settings, load_report, run_bench
    from binpick.progress import Progress

    if args.compare:
        a, b = (load_report(x) for x in args.compare)
        for line in compare_reports(a, b):
            print(line)
        return EXIT_OK
    settings = Settings(parts=tuple(args.part), units=args.units, scenes=args.scenes, count=args.count,
                        seed=args.seed, quality=args.quality, bin=tuple(args.bin), verify=args.verify,
                        strategy=args.strategy, picks=args.picks, pick_quality=args.pick_quality,
                        gripper=args.gripper, workers=args.workers, figures=not args.no_figures)
    from sim.backend import mitsuba

    mitsuba()  # a bad backend is reported before any long work
    report = run_bench(settings, args.out, work=args.work, bar=lambda label, total: Progress(label, total))
    print(summary_text(report))
    print(f"wrote {args.out}/ (report.json" + (", index.html, figures/" if settings.figures else "") +
          f", poses/, scores/) in {report['seconds']:.0f} s")
    return EXIT_OK


def summary_text(report):
    """The report's table as text, for the terminal."""
    from binpick.common import text_table
    from binpick.report import summary_rows

    return text_table(*summary_rows(report))


def _numbers(doc, prefix=""):
    """``{dotted key: number}`` of the numbers in ``doc``'s dicts (lists left out)."""
    out = {}
    for k, v in doc.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_numbers(v, key + "."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool) or v is None:
            if k not in SKIPPED:
                out[key] = v
    return out


def compare_reports(a, b):
    """Lines saying what changed from report ``a`` to report ``b``: settings, machine and
    versions first (the runs are like for like only where these agree), then every number."""
    lines = []
    for section in ("settings", "machine"):
        for k in sorted(set(a.get(section, {})) | set(b.get(section, {}))):
            x, y = a.get(section, {}).get(k), b.get(section, {}).get(k)
            if x != y:
                lines.append(f"{section} {k}: {x} -> {y}")
    if a.get("renderer") != b.get("renderer"):
        lines.append(f"renderer: {a.get('renderer')} -> {b.get('renderer')}")
    for name in sorted(set(a.get("parts", {})) & set(b.get("parts", {}))):
        x, y = a["parts"][name].get("mesh_sha256"), b["parts"][name].get("mesh_sha256")
        if x != y:
            lines.append(f"part {name}: another mesh ({str(x)[:12]} -> {str(y)[:12]})")
    if lines:
        lines.insert(0, "not like for like:")
    na = _numbers({s: a.get(s, {}) for s in COMPARED} | {"seconds": a.get("seconds")})
    nb = _numbers({s: b.get(s, {}) for s in COMPARED} | {"seconds": b.get("seconds")})
    same = 0
    changed = []
    for key in sorted(set(na) | set(nb)):
        x, y = na.get(key), nb.get(key)
        if x == y or (isinstance(x, float) and isinstance(y, float) and abs(x - y) <= 1e-9 * max(1, abs(x))):
            same += 1
            continue
        if key not in na or key not in nb:
            changed.append(f"  {key}: {'absent' if key not in na else _show(x)} -> "
                           f"{'absent' if key not in nb else _show(y)}")
        elif x is None or y is None:
            changed.append(f"  {key}: {_show(x)} -> {_show(y)}")
        else:
            changed.append(f"  {key}: {_show(x)} -> {_show(y)} ({'+' if y >= x else ''}{_show(y - x)})")
    lines.append(f"{len(changed)} numbers changed, {same} the same:" if changed else
                 f"no number changed ({same} compared)")
    return lines + changed


def _show(x):
    if x is None:
        return "none"
    if isinstance(x, int):
        return str(x)
    return f"{x:.4g}"

