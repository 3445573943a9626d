"""The CI accuracy set: a small fixed set of scenes whose recognition scores are committed as
a baseline, so that a change that costs accuracy fails the tests.

The set (:data:`SET`): two parts, two scenes each of :data:`COUNT` parts in a 0.08 m tray
(the default rig's lights reach more of it than of the default 0.15 m bin), rendered at
640x480 with 16 samples per pixel (:data:`QUALITY`; bitwise reproducible), recognised with
trees compiled for the default rig from :data:`TREE_SAMPLES` observations per attitude. Per
part it records AR (MSSD, MSPD, VSD) over the instances at least 0.1 visible and the
per-stage numbers: detections, correct ones (MSSD < 0.1 diameter), the representative
attitude right after the verification and from the tree alone, the median rotation and
translation errors, and the targets by where they were found or lost (``targets_found``,
``targets_wrong_pose``, ... : :data:`sim.score.OUTCOMES`).

``binpick accuracy`` runs the set and compares it with the baseline
(``tests/data/accuracy_baseline.json``); ``binpick accuracy --refresh`` rewrites the baseline,
deliberately. ``tests/test_accuracy.py`` fails when a part's AR drops by more than
:data:`TOLERANCE` and prints every number that changed.
"""

import json
import time
from pathlib import Path

import numpy as np

SET = (("holed_block", 1), ("holed_block", 2), ("l_bracket", 1), ("l_bracket", 2))  # (part, seed)
COUNT = 10
BIN = (0.30, 0.20, 0.08)
TREE_SAMPLES = 8
VERIFY = "sweep"  # the recognizer's default verification
TOLERANCE = 0.05  # AR may drop by this much before the test fails
BASELINE_NAME = Path("tests") / "data" / "accuracy_baseline.json"
BASELINE = Path(__file__).resolve().parents[1] / BASELINE_NAME  # in a checkout of the repository


def baseline_path():
    """The baseline file: the checkout's this module belongs to, else the one under the
    current folder (an installed binpick run from a checkout)."""
    return BASELINE if BASELINE.parent.is_dir() else Path.cwd() / BASELINE_NAME


def quality():
    from sim.rig import Quality

    return Quality("accuracy", 640, 480, 16, 3)


def run_set(work, *, progress=None, trees=None):
    """``dict``: the set's numbers (module docstring), its scenes rendered into ``work`` (a
    folder; scenes already there are read back, not rendered again); ``trees`` (part name ->
    tree, optional): trees compiled as the set compiles them (default: compiled here, never
    from the cache, so a stale tree cannot pass)."""
    from scenes.errors import InputError
    from scenes.library import load_part
    from scenes.recipe import BinSpec, PartCount, RigSpec, SceneRecipe
    from sim.scene_folder import load_scene, render_scene, write_scene
    from sim.score import pool_scores, poses_document, score_scene
    from tree.apparent import Sensor
    from tree.compile import cached_tree
    from vision.maps import compute_maps
    from vision.recognize import recognize

    say = progress or (lambda text: None)
    sensor = Sensor.from_rig(RigSpec())
    given, parts, trees, per = trees or {}, {}, {}, {}
    t0 = time.perf_counter()
    for name, seed in SET:
        if name not in parts:
            parts[name] = load_part(name)
            if name in given:
                trees[name] = given[name]
            else:
                say(f"tree of {name}")
                trees[name], _ = cached_tree(parts[name], sensor, cache=False, samples=TREE_SAMPLES)  # never stale
        folder = Path(work) / f"{name}-{seed}"
        recipe = SceneRecipe(parts=(PartCount(name, COUNT),), seed=seed, bin=BinSpec(inner_size=BIN))
        try:
            scene = load_scene(folder)
            if scene.recipe != recipe or scene.quality != quality():
                say(f"{folder.name} holds another recipe or quality: rendering it again")
                scene = None
        except InputError:
            scene = None
        if scene is None:
            say(f"rendering {folder.name}")
            write_scene(render_scene(recipe, quality(), parts={name: parts[name]}), folder)
            scene = load_scene(folder)
        say(f"recognising {folder.name}")
        maps = compute_maps(scene.images, scene.cameras, scene.lights, scene.recipe.bin)
        rec = recognize(maps, scene.cameras[0], trees[name], parts[name], scene.recipe.bin, verify_mode=VERIFY)
        doc = poses_document(rec, folder, scene, trees[name], maps.labels, strategy="height")
        json.dumps(doc, allow_nan=False)  # what binpick recognize writes must be plain JSON
        s = score_scene(scene, doc, {name: parts[name]}, trees={name: trees[name]})
        per.setdefault(name, []).append(s)
    from sim.backend import mitsuba

    out = {"set": [list(x) for x in SET], "count": COUNT, "bin": list(BIN), "tree_samples": TREE_SAMPLES,
           "variant": mitsuba()[1], "verify": VERIFY, "parts": {}, "seconds": time.perf_counter() - t0}
    for name, scores in per.items():
        rows = [s["parts"][name]["visible>=0.1"] for s in scores]
        n = sum(r.get("targets", 0) for r in rows)
        dets = [d for s in scores for d in s["detections"] if d.get("source_instance") is not None]

        def pooled(key):
            return float(sum(r["targets"] * r[key] for r in rows if r.get("targets")) / n) if n else None

        out["parts"][name] = {
            "targets": n, "AR": pooled("AR"), "AR_MSSD": pooled("AR_MSSD"), "AR_MSPD": pooled("AR_MSPD"),
            "AR_VSD": pooled("AR_VSD"), "detections": sum(len(s["detections"]) for s in scores),
            "correct": sum(bool(d.get("correct")) for d in dets),
            "attitude_right": sum(bool(d.get("attitude_right")) for d in dets),
            "tree_attitude_right": sum(bool(d.get("tree_attitude_right")) for d in dets),
            "rotation_error_deg_median": float(np.median([d["rotation_error_deg"] for d in dets])) if dets else None,
            "translation_error_mm_median": (float(np.median([d["translation_error_mm"] for d in dets]))
                                            if dets else None),
            **{f"targets_{o}": c for o, c in pool_scores(scores, name, min_visible=0.1)["outcomes"].items()}}
    return out


def read_baseline(path):
    """The baseline at ``path``, checked: a JSON object with per-part numbers."""
    from scenes.errors import InputError

    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"--baseline {path}: cannot be read ({exc}); expected the baseline written by "
                         "binpick accuracy --refresh (run from the repository's checkout)") from None
    if not (isinstance(doc, dict) and isinstance(doc.get("parts"), dict)
            and all(isinstance(v, dict) for v in doc["parts"].values())):
        raise InputError(f"--baseline {path}: not a baseline (no per-part numbers); expected the file written by "
                         "binpick accuracy --refresh")
    return doc


def compare(now, baseline, *, tolerance=TOLERANCE):
    """``(failures, changes)``: lines naming each part whose AR dropped by more than
    ``tolerance`` from ``baseline``, and every per-stage number that changed."""
    failures, changes = [], []
    if baseline.get("variant") not in (None, now.get("variant")):
        changes.append(f"Mitsuba variant: {baseline['variant']} -> {now.get('variant')} (images differ)")
    if baseline.get("verify") not in (None, now.get("verify")):
        changes.append(f"verification: {baseline['verify']} -> {now.get('verify')}")
    for name, old in baseline["parts"].items():
        new = now["parts"].get(name)
        if new is None:
            failures.append(f"{name}: not in this run")
            continue
        for key, was in old.items():
            got = new.get(key)
            if got != was and not (isinstance(got, float) and isinstance(was, float) and abs(got - was) < 1e-9):
                changes.append(f"{name} {key}: {was} -> {got}")
        if old.get("AR") is not None and (new.get("AR") is None or new["AR"] < old["AR"] - tolerance):
            failures.append(f"{name}: AR {old['AR']:.3f} -> {new.get('AR')}, a drop over {tolerance}")
    return failures, changes
