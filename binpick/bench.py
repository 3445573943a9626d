"""``binpick bench``: the whole bench in one run, and its report folder.

The stages, each with its progress bar (:mod:`binpick.progress`):

1. **trees**: each part's interpretation tree, compiled for the rig and the image size
   (cached: ``tree.compile.cached_tree``).
2. **scenes**: ``scenes`` bins of ``count`` parts of each part, seeds ``seed`` ..
   ``seed + scenes - 1``, dropped and rendered at ``quality``. They are kept in the work folder
   (default: the cache's ``bench-scenes``); a scene already there with the same recipe and
   quality is read back, since the same recipe and seed give the same scene.
3. **recognition**: per scene, the maps, the recognizer with the part's tree, and the BOP
   scores against the ground truth (``sim.score``), pooled per part (:func:`sim.score.pool_scores`).
4. **picking**: the vision policy (``vision.policy.VisionPolicy``) in ``binpick/BinPick-v0`` on
   the pile of each part's first scene (the same recipe and seed drop the same pile), up to
   ``picks`` attempts, the bin seen at ``pick_quality`` after each.
5. **report**: ``report.json`` (every number, with the settings, versions, machine and seeds),
   ``index.html`` with the figures (:mod:`binpick.report`), ``poses/`` (each scene's poses
   file, for ``binpick score``) and ``scores/``.

The report folder is built beside its place and moved in at the end: an interrupted run leaves
an earlier report as it was. Only a new or empty folder, or an earlier report, is written over.
"""

import json
import logging
import os
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from scenes.errors import InputError

log = logging.getLogger(__name__)

REPORT_FORMAT = "binpick.bench/1"
TRAY = (0.30, 0.20, 0.08)  # the default rig's lights reach more of it than of the default 0.15 m bin (issue 4)
TOP = 5


@dataclass(frozen=True)
class Settings:
    """What a bench run does (module docstring); the defaults are the README's main job."""

    parts: tuple = ("holed_block",)
    units: str = "mm"
    scenes: int = 2
    count: int = 20
    seed: int = 1
    quality: str = "default"
    bin: tuple = TRAY
    verify: str = "sweep"
    strategy: str = "height"
    picks: int = 5
    pick_quality: str = "fast"
    gripper: str = "suction"
    workers: int = None
    tree_samples: int = None  # observations per attitude of a tree compiled here (None: the compiler's default)
    figures: bool = True
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        from sim.rig import QUALITIES
        from vision.recognize import STRATEGIES
        from vision.verify import VERIFY_MODES

        for name, value, least in (("scenes", self.scenes, 1), ("count", self.count, 1), ("picks", self.picks, 0),
                                   ("seed", self.seed, 0)):
            if not isinstance(value, int) or value < least:
                raise InputError(f"--{name} {value!r}: expected an integer >= {least}")
        for name, value, allowed in (("quality", self.quality, QUALITIES),
                                     ("pick-quality", self.pick_quality, QUALITIES),
                                     ("verify", self.verify, VERIFY_MODES), ("strategy", self.strategy, STRATEGIES),
                                     ("gripper", self.gripper, ("suction", "parallel_jaw")),
                                     ("units", self.units, ("mm", "m"))):
            if value not in allowed:
                raise InputError(f"--{name} {value!r}: expected one of {', '.join(allowed)}")
        if not self.parts:
            raise InputError("--part: none given; expected at least one built-in part name or mesh file")
        if len(self.bin) != 3 or not all(isinstance(x, (int, float)) and 0.05 <= x <= 2.0 for x in self.bin):
            raise InputError(f"--bin {' '.join(map(str, self.bin))}: expected width, depth and height in metres, "
                             "each 0.05-2")

    def recipe(self, part, seed):
        """The ``scenes.recipe.SceneRecipe`` of ``part``'s scene with ``seed``."""
        from scenes.library import is_mesh_path
        from scenes.recipe import BinSpec, PartCount, SceneRecipe

        spec = str(Path(part).resolve()) if is_mesh_path(part) else part
        return SceneRecipe(parts=(PartCount(spec, self.count, self.units),), seed=seed,
                           bin=BinSpec(inner_size=tuple(float(x) for x in self.bin)))

    def seeds(self):
        return list(range(self.seed, self.seed + self.scenes))

    def to_dict(self):
        d = asdict(self)
        d["parts"], d["bin"] = list(self.parts), list(self.bin)
        return d


def _quiet(label, total):
    from binpick.progress import Progress

    return Progress(label, total, enabled=False)


def run_bench(settings, out, *, work=None, bar=None):
    """Run the bench (module docstring) and write its report folder ``out``; returns the
    report (the ``dict`` of ``report.json``). ``bar(label, total)`` makes a stage's progress bar
    (:class:`binpick.progress.Progress`; default: none); ``work`` holds the scenes."""
    from scenes.files import cache_dir

    bar = bar or _quiet
    work = Path(work) if work is not None else cache_dir() / "bench-scenes"
    t_start = time.perf_counter()
    folder = report_folder(out)  # a bad --out, --work or --part fails before any work
    w = work.resolve()
    if w == folder.out or folder.out in w.parents or w in folder.out.parents:
        raise InputError(f"--work {work}: inside --out {out} or holding it; expected the scenes kept apart from "
                         "the report folder (it is replaced as a whole)")
    parts = _load_parts(settings)
    with folder as stage:
        for sub in ("figures", "poses", "scores"):
            (stage / sub).mkdir()
        trees, timings = _trees(settings, parts, bar)
        scenes = _scenes(settings, parts, work, bar)
        timings["scenes_s"] = sum(s["render_s"] or 0.0 for s in scenes)
        recognition, kept = _recognition(settings, parts, trees, scenes, stage, bar)
        timings["recognition_s"] = sum(s["maps_s"] + s["recognition_s"] + s["score_s"] for s in scenes)
        picking = _picking(settings, parts, trees, kept, bar)
        timings["picking_s"] = sum(p.get("seconds", 0.0) for p in picking.values())
        report = _document(settings, parts, trees, scenes, recognition, picking, timings, work)
        if settings.figures:
            from binpick.report import write_figures, write_index

            b = bar("report", 1)
            t0 = time.perf_counter()
            try:  # a picture that cannot be drawn costs the picture, not the run's numbers
                report["figures"] = write_figures(report, kept, stage / "figures", progress=b.note)
            except Exception as exc:  # noqa: BLE001 - reported in the report and the log
                log.warning("the report's figures failed (%s: %s); report.json is complete", type(exc).__name__, exc)
                report["figures"], report["figures_error"] = {}, f"{type(exc).__name__}: {exc}"
            report["timings"]["report_s"] = time.perf_counter() - t0
            b.step()
            b.close()
        report["seconds"] = time.perf_counter() - t_start
        if settings.figures:
            write_index(report, stage / "index.html")
        _write_json(stage / "report.json", report)
    return report


def _load_parts(settings):
    """``{name: (spec, scenes.part.Part)}`` of ``--part``: the report names a part by its name,
    the scenes, scores and env by its recipe's spec (a mesh file's resolved path)."""
    from scenes.library import load_part

    parts = {}
    for given in settings.parts:
        spec = settings.recipe(given, settings.seed).parts[0].part
        part = load_part(spec, units=settings.units)
        if part.name in parts:
            raise InputError(f"--part {given}: {part.name!r} is named twice; expected each part once")
        parts[part.name] = (spec, part)
    return parts


def _trees(settings, parts, bar):
    from sim.rig import quality
    from tree.apparent import Sensor
    from tree.compile import cached_tree

    trees, timings = {}, {"trees": {}}
    b = bar("trees", len(parts))
    for spec, part in parts.values():
        recipe = settings.recipe(spec, settings.seed)
        b.note(f"{part.name}: compiling (cached after the first run)")
        t0 = time.perf_counter()
        sensor = Sensor.from_rig(recipe.rig, quality(settings.quality))
        more = {} if settings.tree_samples is None else {"samples": settings.tree_samples}
        tree, cached = cached_tree(part, sensor, **more)
        timings["trees"][part.name] = {"seconds": time.perf_counter() - t0, "cached": cached}
        trees[part.name] = tree
        b.step(part.name)
    b.close()
    return trees, timings


def _scene_key(recipe, quality, part):
    """The folder name of a cached scene: what decides its bytes (the recipe, the quality, the
    part's mesh, the renderer's versions and variant) hashed."""
    import hashlib

    from binpick.about import versions
    from sim.backend import mitsuba

    blob = json.dumps([recipe.to_json(), quality, part.mesh_hash, mitsuba()[1], versions(("mitsuba", "drjit",
                                                                                          "pybullet", "coacd"))])
    digest = hashlib.sha256(blob.encode()).hexdigest()[:12]
    return f"{part.name}-n{recipe.parts[0].count}-s{recipe.seed}-{quality}-{digest}"


def _scenes(settings, parts, work, bar):
    from sim.rig import quality
    from sim.scene_folder import load_scene, render_scene, write_scene

    out = []
    b = bar("scenes", len(parts) * settings.scenes)
    for name, (spec, part) in parts.items():
        for seed in settings.seeds():
            recipe = settings.recipe(spec, seed)
            folder = work / _scene_key(recipe, settings.quality, part)
            scene, seconds = None, None
            try:
                scene = load_scene(folder)
                if scene.recipe != recipe or scene.quality != quality(settings.quality):
                    scene = None
            except InputError:
                scene = None
            if scene is None:
                t0 = time.perf_counter()
                rendered = render_scene(recipe, settings.quality, parts={spec: part},
                                        progress=lambda text: b.note(f"{name} seed {seed}: {text}"))
                folder.parent.mkdir(parents=True, exist_ok=True)
                write_scene(rendered, folder)
                seconds = time.perf_counter() - t0
                scene = load_scene(folder)
            seen = sum(1 for i in scene.instances if i.visible_fraction[0] > 0)
            out.append({"part": name, "spec": spec, "seed": seed, "folder": str(folder), "scene": scene, "instances":
                        len(scene.instances), "seen": seen, "render_s": seconds, "drop_ok": bool(scene.ok)})
            b.step(f"{name} seed {seed}" + (" (read back)" if seconds is None else f" ({seconds:.0f} s)"))
    b.close()
    return out


def _recognition(settings, parts, trees, scenes, stage, bar):
    from sim.score import pool_scores, poses_document, score_scene
    from vision.maps import compute_maps
    from vision.recognize import recognize

    b = bar("recognition", len(scenes))
    per_part, kept = {}, {}
    for s in scenes:
        name, spec, scene = s["part"], s["spec"], s.pop("scene")
        part, tree = parts[name][1], trees[name]
        t0 = time.perf_counter()
        maps = compute_maps(scene.images, scene.cameras, scene.lights, scene.recipe.bin)
        t1 = time.perf_counter()
        rec = recognize(maps, scene.cameras[0], tree, part, scene.recipe.bin, strategy=settings.strategy,
                        verify_mode=settings.verify, workers=settings.workers)
        t2 = time.perf_counter()
        doc = poses_document(rec, s["folder"], scene, tree, maps.labels, strategy=settings.strategy)
        for d in doc["detections"]:  # the scene's name for the part (a mesh file's path)
            d["part"] = spec
        scores = score_scene(scene, doc, {spec: part}, trees={spec: tree})
        t3 = time.perf_counter()
        key = f"{name}-s{s['seed']}"
        _write_json(stage / "poses" / f"{key}.json", doc)
        _write_json(stage / "scores" / f"{key}.json", scores)
        row = scores["parts"].get(spec, {}).get("visible>=0.5", {})
        s.update({"maps_s": t1 - t0, "recognition_s": t2 - t1, "score_s": t3 - t2, "detections": len(rec.detections),
                  "rejections": len(rec.rejections), "bin_regions": len(rec.bin_regions), "regions": len(maps.regions),
                  "targets": row.get("targets", 0), "AR": row.get("AR"), "poses": f"poses/{key}.json",
                  "scores": f"scores/{key}.json",
                  "errors": [{k: d[k] for k in ("score", "rotation_error_deg", "translation_error_mm", "mssd_mm",
                                                "correct", "visible_fraction", "attitude_right", "tree_attitude_right")
                              if k in d} for d in scores["detections"] if d.get("source_instance") is not None]})
        per_part.setdefault(name, []).append(scores)
        if name not in kept:  # the first scene of each part, for the figures and the picks
            kept[name] = {"scene": scene, "maps": maps, "recognition": rec, "doc": doc, "scores": scores,
                          "tree": tree, "part": part}
        b.step(f"{key}: {len(rec.detections)} detections, AR {row.get('AR') or 0:.2f} ({t2 - t1:.0f} s)")
    b.close()
    pooled = {name: pool_scores(sc, parts[name][0], top=TOP) for name, sc in per_part.items()}
    for name, p in pooled.items():
        mine = [s for s in scenes if s["part"] == name]
        p["recognition_s_mean"] = sum(s["recognition_s"] for s in mine) / len(mine)
        p["recognition_s_max"] = max(s["recognition_s"] for s in mine)
        p["maps_s_mean"] = sum(s["maps_s"] for s in mine) / len(mine)
        p["diameter_mm"] = 1e3 * per_part[name][0]["parts"][parts[name][0]]["diameter_m"]
    return pooled, kept


def _picking(settings, parts, trees, kept, bar):
    from binpick.picking import make_env, run_policy
    from sim.rig import quality
    from tree.apparent import Sensor
    from vision.policy import VisionPolicy

    out = {}
    if settings.picks == 0:
        return out
    for name, (spec, part) in parts.items():
        b = bar("picking", settings.picks)
        b.note(name)
        t0 = time.perf_counter()
        recipe = settings.recipe(spec, settings.seed)
        same = Sensor.from_rig(recipe.rig, quality(settings.pick_quality)).to_dict() == trees[name].sensor.to_dict()
        env = make_env(recipe, settings.gripper, "images", settings.pick_quality, pick_budget=settings.picks)
        try:  # the recognition's tree where the images are as large; else the policy's own (cached)
            policy = VisionPolicy(env, trees={spec: trees[name]} if same else None, strategy=settings.strategy,
                                  verify_mode=settings.verify, workers=settings.workers, progress=b.note)
            steps, seen = [], []
            recorder = _Recorder(policy, env.unwrapped.coding, seen)

            def on_step(info):
                steps.append({"reason": info["reason"], "cycle_time": float(info["cycle_time"]),
                              "target": int(info["target"]), "target_pose": np.asarray(info["target_pose"]).tolist(),
                              "planned": bool(policy.last.get("planned", False)), "source": policy.last.get("source"),
                              "lifted": list(info["lifted"]),
                              "escaped": list(info["escaped"])})
                b.step(f"{info['reason']}")

            pile = kept[name]["scene"]  # the first scene's pile, as it was rendered
            poses = np.stack([i.T_world_obj for i in sorted(pile.instances, key=lambda i: i.id)])
            if len(poses) != settings.count:
                raise InputError(f"scene {pile.recipe.seed} of {name}: {len(poses)} parts, not the recipe's "
                                 f"{settings.count}; expected a complete scene folder (delete it from --work)")
            summary = run_policy(env, recorder, [settings.seed], on_step=on_step, options={"poses": poses})
        finally:
            env.close()
            b.close()
        summary.update({"steps": steps, "seconds": time.perf_counter() - t0, "pile_seed": settings.seed,
                        "bin_parts": len(poses)})
        out[name] = summary
        kept[name]["picks_seen"] = seen[:len(steps)]
    return out


class _Recorder:
    """The vision policy, keeping what it saw and did at each pick for the report's picture:
    camera 0's image, its calibration, the target's recognised pose and the decoded pick."""

    name = "vision"

    def __init__(self, policy, coding, seen):
        self.policy, self.coding, self.seen = policy, coding, seen

    @property
    def last(self):
        return self.policy.last

    def reset(self, *, seed=None):
        self.policy.reset(seed=seed)

    def __call__(self, observation, info=None):
        action = self.policy(observation, info)
        target = self.policy.last.get("target")
        from sim.rig import Camera

        images = np.array(observation["images"][0], dtype=np.float32)  # camera 0 under each light
        camera = Camera("camera0", images.shape[-1], images.shape[-2], np.array(observation["K"][0]),
                        np.array(observation["T_world_cam"][0]))
        self.seen.append({"images": images, "camera": camera, "target": None if target is None else dict(target),
                          "pick": self.coding.decode(action), "planned": bool(self.policy.last.get("planned")),
                          "source": self.policy.last.get("source")})
        return action


def _document(settings, parts, trees, scenes, recognition, picking, timings, work):
    import sys

    from binpick.about import PACKAGES, machine
    from sim.backend import mitsuba

    return {"format": REPORT_FORMAT, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "command": " ".join(["binpick"] + sys.argv[1:]) if Path(sys.argv[0]).name == "binpick" else None,
            "settings": settings.to_dict(), "machine": machine(*PACKAGES), "renderer": mitsuba()[1], "work": str(work),
            "parts": {name: {"source": spec, "mesh_sha256": part.mesh_hash,
                             "tree": {"groups": len(trees[name].groups), "attitudes": len(trees[name].attitudes),
                                      **timings["trees"][name]}}
                      for name, (spec, part) in parts.items()},
            "scenes": scenes, "recognition": recognition, "picking": picking,
            "timings": {k: v for k, v in timings.items() if k != "trees"}}


def plain(obj):
    """``obj`` as plain JSON values: numpy numbers as Python's, tuples as lists, a number that
    is not finite as None."""
    import math

    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def _write_json(path, obj):
    from scenes.files import atomic_write_text

    atomic_write_text(path, json.dumps(plain(obj), indent=1, allow_nan=False) + "\n")


class report_folder:
    """Context manager: a fresh folder to write a report into, moved to ``out`` at the end
    (module docstring). ``out`` may be new, empty, or an earlier report (its ``report.json``
    says so); anything else is refused before the work starts."""

    def __init__(self, out):
        self.shown, self.out = out, Path(out).resolve()
        cwd = Path.cwd().resolve()
        if self.out == cwd or self.out in cwd.parents:
            raise InputError(f"--out {out}: is the current folder or holds it; expected a folder of its own")
        if self.out.exists():
            if not self.out.is_dir():
                raise InputError(f"--out {out}: exists and is not a folder; expected a new folder or an earlier report")
            if any(self.out.iterdir()) and not _is_report(self.out / "report.json"):
                raise InputError(f"--out {out}: holds files but no binpick bench report.json; expected a new, empty "
                                 "or earlier report folder")
        elif not self.out.parent.is_dir():
            raise InputError(f"--out {out}: folder {self.out.parent} does not exist; expected an existing folder")

    def __enter__(self):
        try:
            self.stage = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.", suffix=".partial", dir=self.out.parent))
        except OSError as exc:
            raise InputError(f"--out {self.shown}: cannot create a folder there ({exc.strerror or exc}); "
                             "expected a writable location") from exc
        return self.stage

    def __exit__(self, kind, exc, tb):
        if kind is not None:
            shutil.rmtree(self.stage, ignore_errors=True)
            return False
        os.chmod(self.stage, 0o755)
        old = None
        if self.out.exists() and any(self.out.iterdir()) and not _is_report(self.out / "report.json"):
            raise InputError(f"--out {self.shown}: other files appeared there during the run; the new report is "
                             f"left in {self.stage}")
        if self.out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.", suffix=".old", dir=self.out.parent))
            os.rename(self.out, old / "report")
        os.rename(self.stage, self.out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return False


def _is_report(path):
    try:
        return json.loads(Path(path).read_text(encoding="utf-8")).get("format") == REPORT_FORMAT
    except (OSError, ValueError, AttributeError):
        return False


def load_report(path):
    """The report ``dict`` of a ``report.json`` (or of the folder holding one), checked."""
    p = Path(path)
    if p.is_dir():
        p = p / "report.json"
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"--compare {path}: cannot be read ({exc.strerror or exc}); expected a binpick bench "
                         "report.json") from None
    except ValueError as exc:
        raise InputError(f"--compare {path}: not JSON ({exc}); expected a binpick bench report.json") from None
    if not isinstance(doc, dict) or doc.get("format") != REPORT_FORMAT:
        raise InputError(f"--compare {path}: not a binpick bench report (format "
                         f"{doc.get('format') if isinstance(doc, dict) else None!r}); expected {REPORT_FORMAT!r}")
    return doc
