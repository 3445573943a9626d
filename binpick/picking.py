"""Episodes of a policy in ``binpick/BinPick-v0``, summarised; and the ``binpick pick``
subcommand (:mod:`binpick.cli` parses its arguments). ``benchmarks/picking.py`` runs the same."""

import time

from binpick.common import EXIT_OK, out_file, recipe_from_args
from scenes.errors import InputError

POLICIES = ("vision", "oracle", "random")


def make_env(recipe, gripper, obs_mode, quality, render_mode=None, pick_budget=None):
    import gymnasium as gym

    from sim.registration import register

    register()
    return gym.make("binpick/BinPick-v0", recipe=recipe, gripper=gripper, obs_mode=obs_mode, quality=quality,
                    render_mode=render_mode, pick_budget=pick_budget)


def make_policy(name, env, *, progress=None):
    """The policy called ``name`` (one of :data:`POLICIES`) for ``env``."""
    from sim.policies import OraclePolicy, RandomPolicy

    if name == "oracle":
        return OraclePolicy(env)
    if name == "random":
        return RandomPolicy(env, seed=0)
    if name == "vision":
        from vision.policy import VisionPolicy

        return VisionPolicy(env, progress=progress)
    raise InputError(f"--policy {name!r}; expected one of {', '.join(POLICIES)}")


def _planned(policy):
    if getattr(policy, "planned", None) is not None:
        return bool(policy.planned)
    return bool(getattr(policy, "last", {}).get("planned", True))


def run_policy(env, policy, seeds, *, progress=None, on_step=None, options=None):
    """Episodes of ``policy`` in ``env``, one per reset seed in ``seeds``; returns a ``dict``:
    attempts, successes, success_rate, clearance (parts picked over parts dropped), picks per
    simulated hour, reasons (per failure reason, how many), unplanned (of those, how many the
    policy made without a planned grasp), gave_up (episodes a policy that may give up, its
    ``gives_up`` true, ended when its only action left was a blind pick: the oracle with no
    free grasp, the vision policy with nothing recognised or read from the maps but detections
    whose pick failed since the last success), escaped (parts knocked out of the bin), wall
    seconds per step (env and policy), per episode the parts picked, and ``sources``: for a
    policy that says where each action came from (``policy.last["source"]``, the vision
    policy's ``model``, ``maps``, ...), attempts and successes per source.
    ``on_step(info)`` is called after each pick with the step's info; ``options`` are every
    episode's reset options (``poses``: start from a known pile instead of a fresh drop)."""
    count = env.unwrapped.task.count
    reasons, unplanned, episodes, sources = {}, {}, [], {}
    attempts = successes = gave_up = escaped = 0
    cycle = env_s = policy_s = 0.0
    for seed in seeds:
        obs, info = env.reset(seed=int(seed), options=options)
        policy.reset(seed=int(seed))
        steps = picked = 0
        while True:
            t0 = time.perf_counter()
            action = policy(obs, info)
            t1 = time.perf_counter()
            if getattr(policy, "gives_up", False) and not _planned(policy):
                gave_up += 1
                break
            obs, reward, terminated, truncated, info = env.step(action)
            env_s += time.perf_counter() - t1
            policy_s += t1 - t0
            attempts += 1
            steps += 1
            picked += int(info["reason"] == "picked")
            escaped += len(info["escaped"])
            cycle += info["cycle_time"]
            reasons[info["reason"]] = reasons.get(info["reason"], 0) + 1
            source = getattr(policy, "last", {}).get("source")
            if source is not None:
                tally = sources.setdefault(source, {"attempts": 0, "successes": 0})
                tally["attempts"] += 1
                tally["successes"] += int(info["reason"] == "picked")
            if on_step is not None:
                on_step(info)
            if info["reason"] != "picked" and getattr(policy, "name", "") != "random" and not _planned(policy):
                unplanned[info["reason"]] = unplanned.get(info["reason"], 0) + 1
            if terminated or truncated:
                break
        successes += picked
        episodes.append({"seed": int(seed), "picked": picked, "steps": steps})
        if progress is not None:
            progress(f"bin {seed}: {picked} of {count} picked")
    return {"attempts": attempts, "successes": successes, "success_rate": successes / max(attempts, 1),
            "clearance": sum(e["picked"] for e in episodes) / max(count * len(episodes), 1),
            "picks_per_sim_hour": 3600.0 * successes / cycle if cycle > 0 else 0.0, "reasons": reasons,
            "unplanned": unplanned, "gave_up": gave_up, "escaped": escaped, "env_s_per_step": env_s / max(attempts, 1),
            "policy_s_per_step": policy_s / max(attempts, 1), "episodes": episodes, "sources": sources}


def cmd_pick(args):
    import json

    from scenes.files import atomic_write_text

    out = out_file(args.out, "report") if args.out else None
    recipe = recipe_from_args(args)
    obs_mode = "images" if args.policy == "vision" else "state"
    env = make_env(recipe, args.gripper, obs_mode, args.quality)
    policy = make_policy(args.policy, env, progress=lambda text: print(text, flush=True))
    seeds = range(args.seed, args.seed + args.bins)
    summary = run_policy(env, policy, seeds, progress=lambda text: print(text, flush=True))
    env.close()
    fails = ", ".join(f"{k} {v}" for k, v in sorted(summary["reasons"].items()) if k != "picked") or "none"
    if summary["gave_up"]:
        fails += f"; nothing left to pick in {summary['gave_up']} of {args.bins} bins"
    print(f"{args.policy} policy, {args.gripper}: {summary['successes']} of {summary['attempts']} picks succeeded "
          f"({100 * summary['success_rate']:.1f}%), {100 * summary['clearance']:.1f}% of the parts cleared, "
          f"{summary['picks_per_sim_hour']:.0f} picks per simulated hour; failures: {fails}")
    if out is not None:
        doc = {"policy": args.policy, "gripper": args.gripper, "recipe": recipe.to_dict(), "seeds": list(seeds),
               "quality": args.quality if obs_mode == "images" else None, **summary}
        atomic_write_text(out, json.dumps(doc, indent=1) + "\n")
    return EXIT_OK
