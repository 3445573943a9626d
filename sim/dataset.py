"""Datasets at scale: ``N`` scenes of one recipe, rendered by a local process pool or a Ray
cluster, into one folder that a rerun resumes.

Layout::

    DIR/
      manifest.json         written before anything else, then rewritten (atomically) after each
                            completed scene: format, the recipe, the quality preset, the renderer
                            (Mitsuba, drjit, variant), and per completed scene its index, seed, the
                            SHA-256 of its scene.json (which lists the SHA-256 of every other file),
                            instance count, drop check, and the seconds and threads it took
      scenes/000000/        scene 0: a normal scene folder (sim.scene_folder.load_scene reads it)
      scenes/000001/ ...
      bop/                  with ``bop=True``: sim.bop.export_bop of scenes 0..N-1
      .lock                 held (flock) while a run works in DIR
      .binpick-stage-*      a scene being written (a killed run leaves it; the next removes it)
      .manifest.json.*.tmp  the manifest being rewritten (likewise)

**Seeds.** Scene ``k`` (0-based) is the recipe with seed ``recipe.seed + k``, and its
``recipe.json`` says so: scene ``k`` is, byte for byte, the folder ``binpick scene`` writes
for that recipe and seed at the same quality.

**Work.** One task per scene, :func:`sim.dataset_tasks.render_task`: a top-level function
that drops and renders scene ``k`` and returns its files as bytes. A spawned process pool
(never forked: the driver has Mitsuba, drjit and maybe OpenCV initialised) and Ray run the
same function; the driver alone writes folders and the manifest. ``K`` workers (at most one
per scene left to render) on ``C`` cores each render with ``max(1, C // K)`` drjit threads.
The scenes do not depend on ``K``.

**Resuming.** A scene's files are written into a staging folder under ``DIR``, flushed to
disk, renamed into ``scenes/``, and only then entered in the manifest. A rerun skips the
scenes whose folder matches their manifest entry (every file's checksum), drops from the
manifest and renders again any that does not, renders a folder that is not in the manifest
again (it may have been renamed into place just before a kill), and removes stale staging
folders and the manifest's temporaries (a kill during a rewrite of the manifest leaves one).
A run takes the lock before it looks at what the folder holds, so a second run meets the lock
and not the first one's files half-written, and only the run holding the lock removes
anything. So a killed run never leaves a scene marked complete that is not, and a resumed
dataset equals an uninterrupted one bit for bit. A rerun with another recipe, quality or
renderer is refused, as is a manifest that cannot be read. A rerun with a larger ``N``
extends the dataset; one with a smaller ``N`` leaves the scenes past it as they are.
"""

import contextlib
import hashlib
import json
import logging
import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from scenes.errors import InputError
from scenes.files import STAGE_PREFIX, atomic_write_json
from scenes.recipe import SEED_MAX, SceneRecipe
from sim.dataset_tasks import PoolRunner, RayRunner, SceneTask, import_ray
from sim.rig import Quality, quality as quality_preset

log = logging.getLogger(__name__)

FORMAT = "binpick-dataset"
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
SCENES = "scenes"
BOP = "bop"
LOCK = ".lock"
OWNED = (MANIFEST, SCENES, BOP, LOCK)
SEEDS = "scene k (folder scenes/<k, six digits>) is the recipe with seed recipe.seed + k"
# the names scenes.files.atomic_write_json stages the manifest under: tempfile.mkstemp's, with the
# prefix ".manifest.json." and the suffix ".tmp" (8 random characters of [a-z0-9_] between)
MANIFEST_TEMP = re.compile(re.escape(f".{MANIFEST}.") + "[a-z0-9_]{8}" + re.escape(".tmp"))


def scene_name(index):
    """``str``: the folder name of scene ``index`` (``000000``, ``000001``, ...)."""
    return f"{index:06d}"


def scene_recipe(recipe, index):
    """The recipe of scene ``index``: ``recipe`` with seed ``recipe.seed + index``."""
    return recipe.replace(seed=recipe.seed + index)


@dataclass(frozen=True)
class DatasetRun:
    """What :func:`build_dataset` did.

    Attributes
    ----------
    out : pathlib.Path
    scenes : int
        Scenes 0..scenes-1 are complete.
    rendered, skipped : int
        Rendered in this run; found complete and kept.
    seconds : float
        Wall-clock seconds of the whole run: checking the complete scenes, starting the workers
        (or Ray), rendering, the BOP export.
    render_seconds : float
        Wall-clock seconds of the rendering alone: from the tasks' submission to the last scene
        stored (0 when none was rendered).
    workers, threads : int
        Worker processes (or Ray tasks at a time) and drjit threads per worker.
    failed_piles : tuple of int
        Scenes whose pile failed the drop's checks on every attempt (written all the same).
    variant : str
        Mitsuba's variant.
    bop : dict or None
        :func:`sim.bop.export_bop`'s summary with ``bop=True``.
    """

    out: Path
    scenes: int
    rendered: int
    skipped: int
    seconds: float
    render_seconds: float
    workers: int
    threads: int
    failed_piles: tuple
    variant: str
    bop: dict = None

    @property
    def scenes_per_hour(self):
        """Rendered scenes per hour of rendering (``render_seconds``; 0 when none was rendered)."""
        if not self.rendered or self.render_seconds <= 0:
            return 0.0
        return self.rendered / self.render_seconds * 3600.0


def build_dataset(recipe, out, *, scenes, quality="default", workers=None, ray=None, bop=False, progress=None):
    """Render scenes ``0..scenes-1`` of ``recipe`` into the dataset folder ``out``, resuming
    what an earlier run left (see the module docstring).

    Parameters
    ----------
    recipe : scenes.recipe.SceneRecipe
        Scene ``k`` uses it with seed ``recipe.seed + k``.
    out : path-like
    scenes : int
        At least 1.
    quality : str or sim.rig.Quality
    workers : int, optional
        Processes (or Ray tasks at a time); default one per core (of the Ray cluster with ``ray``).
    ray : str, optional
        A Ray cluster's address, or ``"local"`` to start a local Ray instance for the run;
        default: a local process pool.
    bop : bool
        Also export the scenes in BOP layout into ``out/bop`` (:func:`sim.bop.export_bop`).
    progress : callable(done, total, text), optional
        Called once before rendering (``done`` 0, ``total`` the scenes to render) and after
        each scene written.

    Returns
    -------
    DatasetRun
    """
    from sim.backend import mitsuba

    t0 = time.perf_counter()
    count = _count(scenes)
    preset = quality_preset(quality)
    if not isinstance(recipe, SceneRecipe):
        raise InputError(f"recipe: {type(recipe).__name__}; expected a scenes.recipe.SceneRecipe")
    if recipe.seed + count - 1 > SEED_MAX:
        raise InputError(f"--scenes {count}: seeds {recipe.seed}..{recipe.seed + count - 1} pass {SEED_MAX}; "
                         "expected fewer scenes or a smaller recipe seed")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError(f"--workers {workers!r}; expected a whole number of processes, at least 1")
    ray_module = import_ray() if ray is not None else None
    mi, variant = mitsuba()  # a bad backend is reported before any long work
    import drjit

    renderer = {"mitsuba": mi.__version__, "drjit": drjit.__version__, "variant": variant}
    say = progress or (lambda done, total, text: None)
    out = Path(out)
    with _locked(out):
        manifest = _open_manifest(out, recipe, preset, renderer)
        todo, skipped = _plan(out, manifest, count)
        failed = [k for k in skipped if not manifest["scenes"][scene_name(k)]["drop_ok"]]
        tasks = [SceneTask(k, scene_recipe(recipe, k), preset, 1) for k in todo]
        used, render_seconds = (0, 0), 0.0  # workers, threads
        if not tasks:
            say(0, 0, f"all {len(skipped)} complete")
        else:
            _warm_parts(recipe)
            results = RayRunner(ray_module, ray, tasks, workers) if ray is not None else PoolRunner(tasks, workers)
            t_render = time.perf_counter()  # the runner has submitted every task (after Ray's start with ray)
            used = (results.workers, results.threads)
            try:
                say(0, len(todo), f"{len(todo)} to render, {len(skipped)} complete")
                for done, result in enumerate(results, 1):
                    if not _store(out, manifest, result)["drop_ok"]:
                        failed.append(result.index)
                    say(done, len(tasks), f"scene {scene_name(result.index)} in {result.seconds:.1f} s")
                render_seconds = time.perf_counter() - t_render
            finally:
                results.close()
        export = None
        if bop:
            export = _export_bop(out, manifest, count)
    return DatasetRun(out, count, rendered=len(tasks), skipped=len(skipped), seconds=time.perf_counter() - t0,
                      render_seconds=render_seconds, workers=used[0], threads=used[1],
                      failed_piles=tuple(sorted(failed)), variant=variant, bop=export)


def _warm_parts(recipe):
    """Load the recipe's parts and make their convex decompositions here, once, before the
    workers start: otherwise every worker runs CoACD on the same uncached part at the same
    time (the mixed recipe's first two scenes took 245 s each on 2 workers). A bad part is
    also reported before any worker starts."""
    from scenes.decompose import hull_file
    from scenes.library import load_part

    for pc in recipe.parts:
        hull_file(load_part(pc.part, units=pc.units, density=pc.density).mesh)


def _count(scenes):
    if isinstance(scenes, bool) or not isinstance(scenes, int) or scenes < 1:
        raise InputError(f"--scenes {scenes!r}; expected a whole number of scenes, at least 1")
    return scenes


@contextlib.contextmanager
def _locked(out):
    """Check that ``out`` is new, empty or a dataset folder, create it, hold its lock, and only
    then look at what it holds (:func:`_check_contents`): a second run meets the lock, not the
    first one's files half-written."""
    import fcntl

    _check_place(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(out / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot write there ({exc.strerror}); expected a writable folder") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(f"--out {out}: another binpick dataset run is working in it ({LOCK} is locked); "
                             "expected one run per dataset folder") from None
        _check_contents(out)
        yield
    finally:
        os.close(fd)  # releases the lock (as the end of a killed process does)


def _ours(name):
    """``bool``: a name a dataset run writes in its folder."""
    return name in OWNED or name.startswith((STAGE_PREFIX, f".{BOP}.")) or bool(MANIFEST_TEMP.fullmatch(name))


def _check_place(out):
    """Refuse the current folder (or one that holds it), a file, and a folder holding anything a
    dataset run does not write, before the lock file is made there. Reads names only."""
    if out.resolve() == Path.cwd().resolve() or out.resolve() in Path.cwd().resolve().parents:
        raise InputError(f"--out {out}: is the current folder or holds it; expected a folder of its own")
    if not out.exists():
        return
    if not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder; expected a new or dataset folder")
    foreign = sorted(p.name for p in out.iterdir() if not _ours(p.name))
    if foreign:
        raise InputError(f"--out {out}: holds {foreign[0]!r}, not written by binpick dataset; expected a new, "
                         "empty or dataset folder")


def _check_contents(out):
    """Under the lock: remove the manifest's temporaries a killed rewrite left (no other run can be
    writing one), then refuse a folder that holds more than the lock but no manifest."""
    names = sorted(p.name for p in out.iterdir())
    for name in names:
        if MANIFEST_TEMP.fullmatch(name):
            log.info("removing %s, left by an interrupted run", out / name)
            (out / name).unlink(missing_ok=True)
    rest = [n for n in names if n != LOCK and not MANIFEST_TEMP.fullmatch(n)]
    if rest and MANIFEST not in rest:
        raise InputError(f"--out {out}: holds {', '.join(rest)} but no {MANIFEST}; "
                         "expected a dataset folder with its manifest, or a new folder")


def _open_manifest(out, recipe, preset, renderer):
    """The manifest of ``out``, checked against this run's recipe, quality and renderer; a new
    one is written first when there is none."""
    path = out / MANIFEST
    if not path.exists():
        manifest = {"format": FORMAT, "format_version": FORMAT_VERSION, "seeds": SEEDS, "recipe": recipe.to_dict(),
                    "quality": preset.to_dict(), "renderer": renderer, "scenes": {}}
        atomic_write_json(path, manifest)
        return manifest
    manifest = read_manifest(out)
    given, there = json.loads(recipe.to_json()), manifest["recipe"]  # tuples as JSON lists
    if given != there:
        raise InputError(f"the recipe (--recipe, or --part/--count/--seed): {_difference(given, there, 'recipe')}; "
                         f"expected the recipe of the dataset in {out} (its {MANIFEST}) to resume it, or a new --out")
    if preset.to_dict() != manifest["quality"]:
        was = manifest["quality"]
        raise InputError(f"--quality {preset.name}: the dataset in {out} is rendered at {was.get('name')!r} "
                         f"({was.get('width')}x{was.get('height')}, {was.get('spp')} spp); expected --quality "
                         f"{was.get('name')} to resume it, or a new --out")
    if renderer != manifest["renderer"]:
        r = manifest["renderer"]
        raise InputError(f"renderer: Mitsuba {renderer['mitsuba']} {renderer['variant']} (drjit {renderer['drjit']}) "
                         f"here; the dataset in {out} is rendered with Mitsuba {r.get('mitsuba')} {r.get('variant')} "
                         f"(drjit {r.get('drjit')}); expected the same renderer to resume it (see "
                         "$BINPICK_MITSUBA_VARIANT), or a new --out")
    return manifest


def read_manifest(out):
    """The checked ``manifest.json`` of the dataset folder ``out``, as a dict.

    Raises
    ------
    InputError
        It is missing, not JSON, or not a manifest written by :func:`build_dataset`.
    """
    path = Path(out) / MANIFEST
    expected = "expected the manifest binpick dataset writes (move the folder aside to start a new dataset)"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: missing; {expected}") from None
    except (OSError, ValueError, RecursionError) as exc:
        raise InputError(f"{path}: unreadable ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__}); "
                         f"{expected}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or doc.get("format_version") != FORMAT_VERSION:
        what = f"format {doc.get('format')!r} version {doc.get('format_version')!r}" if isinstance(doc, dict) \
            else f"a JSON {type(doc).__name__}"
        raise InputError(f"{path}: {what}; {expected}")
    try:
        recipe = SceneRecipe.from_dict(doc["recipe"], name="recipe")
        Quality(**doc["quality"])
        if not all(isinstance(doc["renderer"][k], str) for k in ("mitsuba", "drjit", "variant")):
            raise TypeError("renderer versions are not strings")
        for name, entry in doc["scenes"].items():
            k = entry["index"]
            if (not isinstance(k, int) or name != scene_name(k) or entry["seed"] != recipe.seed + k
                    or not isinstance(entry["scene_sha256"], str) or len(entry["scene_sha256"]) != 64
                    or not isinstance(entry["drop_ok"], bool)):
                raise ValueError(f"scene {name!r}: entry {entry!r}")
    except InputError as exc:
        raise InputError(f"{path}: {exc}; {expected}") from None
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise InputError(f"{path}: malformed ({type(exc).__name__}: {exc}); {expected}") from None
    return doc


def _difference(given, there, path):
    """The first place two JSON values differ, in words."""
    if isinstance(given, dict) and isinstance(there, dict):
        for key in sorted(set(given) | set(there)):
            if given.get(key) != there.get(key):
                return _difference(given.get(key), there.get(key), f"{path}.{key}")
    if isinstance(given, list) and isinstance(there, list) and len(given) == len(there):
        for k, (a, b) in enumerate(zip(given, there)):
            if a != b:
                return _difference(a, b, f"{path}[{k}]")
    return f"{path} is {json.dumps(given)} here and {json.dumps(there)} in the dataset"


def _plan(out, manifest, count):
    """Remove stale staging folders; return ``(todo, skipped)`` scene indices. An entry whose
    folder does not match is dropped from the manifest (rewritten) before anything is rendered."""
    for stale in list(out.glob(STAGE_PREFIX + "*")) + list(out.glob(f".{BOP}.*")):
        log.info("removing %s, left by an interrupted run", stale)
        if stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
        else:
            stale.unlink(missing_ok=True)
    todo, skipped, dropped = [], [], []
    for k in range(count):
        name = scene_name(k)
        entry = manifest["scenes"].get(name)
        if entry is not None and folder_matches(out / SCENES / name, entry["scene_sha256"]):
            skipped.append(k)
            continue
        if entry is not None:
            log.warning("scene %s does not match the manifest (modified or removed): rendering it again", name)
            dropped.append(name)
        elif (out / SCENES / name).exists():
            log.info("scene %s is not in the manifest (written just before an interruption): rendering it again",
                     name)
        todo.append(k)
    if dropped:
        manifest["scenes"] = {n: e for n, e in manifest["scenes"].items() if n not in dropped}
        atomic_write_json(out / MANIFEST, manifest)
    return todo, skipped


def folder_matches(folder, scene_sha256):
    """``bool``: the scene folder holds exactly the scene files, its ``scene.json`` has SHA-256
    ``scene_sha256``, and every file matches the checksum ``scene.json`` gives it."""
    from sim.scene_folder import SCENE_FILES

    folder = Path(folder)
    try:
        if not folder.is_dir() or sorted(p.name for p in folder.iterdir()) != sorted(SCENE_FILES):
            return False
        data = (folder / "scene.json").read_bytes()
        if hashlib.sha256(data).hexdigest() != scene_sha256:
            return False
        for name, digest in json.loads(data)["files"].items():
            if hashlib.sha256((folder / name).read_bytes()).hexdigest() != digest:
                return False
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False
    return True


def _store(out, manifest, result):
    """Write a worker's scene: staged, flushed, renamed into ``scenes/``, then entered in the
    manifest. Returns the manifest entry."""
    scene_doc = json.loads(result.files["scene.json"])
    if scene_doc["renderer"]["variant"] != manifest["renderer"]["variant"]:
        raise InputError(f"scene {scene_name(result.index)}: rendered with {scene_doc['renderer']['variant']} by a "
                         f"worker; expected {manifest['renderer']['variant']} as the dataset (a Ray node set up "
                         "differently?)")
    name = scene_name(result.index)
    (out / SCENES).mkdir(exist_ok=True)
    final = out / SCENES / name
    stage = Path(tempfile.mkdtemp(prefix=f"{STAGE_PREFIX}{name}-", dir=out))
    old = None
    try:
        os.chmod(stage, 0o777 & ~_umask())
        for fname, data in result.files.items():
            with open(stage / fname, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
        _fsync_dir(stage)
        if final.exists() or final.is_symlink():  # a folder that is not in the manifest, or did not match it
            old = Path(tempfile.mkdtemp(prefix=f"{STAGE_PREFIX}old-{name}-", dir=out))
            os.rename(final, old / name)
        os.rename(stage, final)
        _fsync_dir(out / SCENES)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    entry = {"index": result.index, "seed": result.seed,
             "scene_sha256": hashlib.sha256(result.files["scene.json"]).hexdigest(),
             "instances": scene_doc["instance_count"], "drop_ok": bool(scene_doc["drop_ok"]),
             "seconds": round(result.seconds, 3), "cpu_seconds": round(result.cpu_seconds, 3),
             "threads": result.threads}
    manifest["scenes"][name] = entry
    manifest["scenes"] = dict(sorted(manifest["scenes"].items()))
    atomic_write_json(out / MANIFEST, manifest)
    return entry


def _fsync_dir(path):
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _export_bop(out, manifest, count):
    from sim.bop import MARKER, export_bop

    dirs = [out / SCENES / scene_name(k) for k in range(count)]
    digests = [manifest["scenes"][scene_name(k)]["scene_sha256"] for k in range(count)]
    try:
        done = json.loads((out / BOP / MARKER).read_text(encoding="utf-8"))
        if done.get("scene_sha256") == digests and done.get("scenes") == [str(d) for d in dirs] \
                and not done.get("results"):
            log.info("%s already holds these scenes in BOP layout", out / BOP)
            return done
    except (OSError, ValueError, AttributeError):
        pass
    return export_bop(dirs, out / BOP)
