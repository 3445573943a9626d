"""Picking benchmark: the vision policy, the ground-truth oracle and the random policy clearing
the same bins in ``binpick/BinPick-v0``, side by side, and the env's step rate.

Usage::

    python benchmarks/picking.py [--parts NAME ...] [--policies oracle random vision] \\
        [--grippers suction parallel_jaw] [--bins 20] [--count 20] [--height 0.08] \\
        [--vision-bins 2] [--vision-quality fast] [--speed] [--work DIR]

Bin b of a part is ``env.reset(seed=b)`` (b = 0 .. bins-1) of an env of ``count`` parts in a
0.30 x 0.20 m bin ``height`` deep, so every policy meets the same piles. Oracle and random run
in ``state`` mode (no images needed), the vision policy in ``images`` mode at
``--vision-quality`` on the first ``--vision-bins`` bins. An episode ends when the bin is
empty, after 2 x count picks, or after 5 failed picks in a row. Per policy, part and gripper:
success rate (successful picks over attempts), clearance (parts picked over parts dropped,
pooled), picks per simulated hour (successes over the summed simulated cycle time: approach,
grasp, 15 cm lift, 1 s hold), the failure reasons (with how many of the failures were picks
the policy made without a planned grasp), and wall seconds per step (env and policy apart).
``--speed`` measures the env alone: steps per second in ``state`` mode and with the
``preview`` re-render in ``images`` mode, on oracle actions.

Each row is kept in ``--work`` as it finishes (a rerun of a row replaces it); the report
(``benchmarks/results/picking.json`` and ``.md``, machine named) is made from every row there.
"""

import argparse
import json
import logging
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scenes.files import atomic_write_text  # noqa: E402
from scenes.library import builtin_names  # noqa: E402

from benchmarks.machine import machine, write_results  # noqa: E402
from binpick.picking import POLICIES, make_policy, run_policy  # noqa: E402

def make_env(part, gripper, count, height, obs_mode, quality):
    from binpick.picking import make_env as env_of
    from scenes.recipe import BinSpec, PartCount, SceneRecipe

    recipe = SceneRecipe(parts=(PartCount(part, count),), bin=BinSpec(inner_size=(0.30, 0.20, height)))
    return env_of(recipe, gripper, obs_mode, quality)


def run_row(policy_name, part, gripper, bins, count, height, quality):
    obs_mode = "images" if policy_name == "vision" else "state"
    env = make_env(part, gripper, count, height, obs_mode, quality)
    say = lambda text: logging.info("%s %s %s %s", policy_name, part, gripper, text)  # noqa: E731
    summary = run_policy(env, make_policy(policy_name, env), range(bins), progress=say)
    env.close()
    return {"policy": policy_name, "part": part, "gripper": gripper, "bins": bins, "count": count, "height": height,
            "quality": quality if policy_name == "vision" else None, **summary}


def speed(part, count, height, bins=3):
    """Steps per second of the env alone on oracle actions (time in ``env.step``): ``state``
    mode over ``bins`` bins with each gripper, and ``images`` mode with the ``preview``
    re-render on bin 0 (suction). One env per mode and gripper, reset once per bin, as a user
    runs episodes (Gymnasium's checker wraps only an env's first step)."""
    from sim.policies import OraclePolicy

    out = {}
    for key, mode, gripper, n in (("state", "state", "suction", bins), ("state_jaw", "state", "parallel_jaw", bins),
                                  ("images", "images", "suction", 1)):
        env = make_env(part, gripper, count, height, mode, "preview")
        try:
            oracle = OraclePolicy(env)  # it reads info["state"], there in every mode
            per_bin = [_episode_time(env, oracle, b) for b in range(n)]
        finally:
            env.close()
        steps, seconds = sum(s for s, _ in per_bin), sum(t for _, t in per_bin)
        out[key] = {"gripper": gripper, "steps": steps, "steps_per_s": steps / seconds,
                    "bins": [round(s / t, 2) for s, t in per_bin]}
    return {"part": part, "count": count, "height": height, **out}


def _episode_time(env, oracle, seed):
    """``(steps, seconds in env.step)`` of one oracle episode on bin ``seed``."""
    obs, info = env.reset(seed=seed)
    steps, seconds = 0, 0.0
    while True:
        action = oracle(None, info)
        t0 = time.perf_counter()
        obs, reward, terminated, truncated, info = env.step(action)
        seconds += time.perf_counter() - t0
        steps += 1
        if terminated or truncated:
            return steps, seconds


def report(results):
    lines = [
        "# Picking benchmark (issue 7)",
        "",
        f"Machine: {results['machine']['cpu']}, {results['machine']['cores']} cores, Python "
        f"{results['machine']['python']}. Bins: {results['settings']}.",
        "",
        *([results["note"], ""] if results.get("note") else []),
        "Success: picked over attempts. Clearance: parts picked over parts dropped. Picks per simulated hour: "
        "successes over the summed simulated cycle time (approach, grasp, 15 cm lift, 1 s hold). Failures: "
        "reason x count, `*` the ones the policy made without a planned grasp. The oracle and the vision "
        "policy end a bin (gave up) when their only action left is a blind pick. Success by action source (the "
        "vision policy, `vision.policy`): `model` a grasp on a recognised pose that the maps bear out, `maps` a "
        "pick from the maps alone, `model, unconfirmed` one they do not, `blind` straight down on the bin's "
        "centre (rows run before the vision policy gave up).",
        "",
        "| policy | gripper | part | bins | success | clearance | picks / sim. hour | failures | success by action "
        "source | s per step (env + policy) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    rows = sorted(results["rows"], key=lambda r: (POLICIES.index(r["policy"]), r["gripper"], r["part"]))
    for r in rows:
        fails = ", ".join(f"{k} {v}" + (f" ({r['unplanned'][k]}*)" if r["unplanned"].get(k) else "")
                          for k, v in sorted(r["reasons"].items()) if k != "picked") or "-"
        lines.append(f"| {r['policy']}{' @' + r['quality'] if r['quality'] else ''} | {r['gripper']} | {r['part']} "
                     f"| {r['bins']} x {r['count']} "
                     f"| {100 * r['success_rate']:.1f}% ({r['successes']}/{r['attempts']}) "
                     f"| {100 * r['clearance']:.1f}% | {r['picks_per_sim_hour']:.0f} | {fails}"
                     f"{'; gave up on ' + str(r['gave_up']) + ' bins' if r.get('gave_up') else ''}"
                     f"{'; ' + str(r['escaped']) + ' knocked out of the bin' if r.get('escaped') else ''} "
                     f"| {_sources(r)} | {r['env_s_per_step']:.2f} + {r['policy_s_per_step']:.2f} |")
    for s in results.get("speed", []):
        modes = [f"`state` mode, {s[k].get('gripper', 'suction')}: {s[k]['steps_per_s']:.1f} steps/s over "
                 f"{s[k]['steps']} steps of {len(s[k].get('bins', [0]))} bins "
                 f"(per bin {', '.join(map(str, s[k].get('bins', [])))})"
                 for k in ("state", "state_jaw") if k in s]
        lines += ["", f"Env speed ({s['part']}, {s['count']} parts, oracle actions, time in `env.step`): "
                      + "; ".join(modes) + f"; `images` mode with the `preview` re-render "
                      f"{s['images']['steps_per_s']:.2f} steps/s over {s['images']['steps']} steps."]
    return "\n".join(lines) + "\n"


def _sources(row):
    """``maps 14/15; model 5/5``: successes over attempts per action source, or ``-``."""
    sources = row.get("sources") or {}
    return "; ".join(f"{k} {v['successes']}/{v['attempts']}" for k, v in sorted(sources.items())) or "-"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=builtin_names())
    ap.add_argument("--policies", nargs="+", default=list(POLICIES), choices=POLICIES)
    ap.add_argument("--grippers", nargs="+", default=["suction", "parallel_jaw"])
    ap.add_argument("--bins", type=int, default=20)
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--height", type=float, default=0.08)
    ap.add_argument("--vision-bins", type=int, default=2)
    ap.add_argument("--vision-quality", default="fast")
    ap.add_argument("--speed", action="store_true")
    ap.add_argument("--report-only", action="store_true", help="make the report from the rows in --work, run nothing")
    ap.add_argument("--note", default="", help="a line for the report (how the run was made)")
    ap.add_argument("--work", default=str(Path.home() / ".cache" / "binpick" / "bench-picking"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    for policy in [] if args.report_only else args.policies:
        for gripper in args.grippers:
            for part in args.parts:
                bins = args.vision_bins if policy == "vision" else args.bins
                row = run_row(policy, part, gripper, bins, args.count, args.height, args.vision_quality)
                atomic_write_text(work / f"{policy}-{gripper}-{part}.json", json.dumps(row, indent=1) + "\n")
                logging.info("%s", row)
    if args.speed and not args.report_only:
        atomic_write_text(work / "speed.json", json.dumps(speed(args.parts[0], args.count, args.height)) + "\n")
    rows = [json.loads(p.read_text()) for p in sorted(work.glob("*-*-*.json"))]
    speeds = [json.loads((work / "speed.json").read_text())] if (work / "speed.json").exists() else []
    results = {"machine": machine("pybullet", "mitsuba", "gymnasium"), "rows": rows, "speed": speeds,
               "settings": f"{args.count} parts in 0.30 x 0.20 x {args.height} m, drop seeds from reset(seed=b)",
               "note": args.note}
    write_results(args.out, "picking", results, report)


if __name__ == "__main__":
    main()
