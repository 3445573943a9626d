"""Datasets (sim/dataset.py, binpick dataset): the folders and the manifest, scene k is seed + k,
a run killed with SIGKILL resumes to the scenes of a straight run bit for bit (also one killed while
it rewrote the manifest), what does not match is rendered again, what cannot be resumed is refused
in one line, the rate counts the rendering alone, BOP export, Ray."""

import fcntl
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from binpick.cli import main
from scenes.errors import InputError, MissingDependencyError
from scenes.files import STAGE_PREFIX
from scenes.recipe import PartCount, SceneRecipe
from sim.dataset import MANIFEST, MANIFEST_TEMP, build_dataset, folder_matches, read_manifest, scene_name
from sim.dataset_tasks import cores, thread_share
from sim.scene_folder import load_scene

RECIPE = SceneRecipe(parts=(PartCount("holed_block", 4),), seed=7)
SCENES = 3


def _hashes(out):
    return {name: e["scene_sha256"] for name, e in read_manifest(out)["scenes"].items()}


def _staging(out):
    return sorted(p.name for p in Path(out).glob(STAGE_PREFIX + "*"))


def _args(recipe_file, out, *extra):
    return ["dataset", "--recipe", str(recipe_file), "--scenes", str(SCENES), "--quality", "preview",
            "--out", str(out), *extra]


@pytest.fixture(scope="module")
def recipe_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("recipe") / "four_blocks.json"
    path.write_text(RECIPE.to_json())
    return path


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """An uninterrupted run of 3 scenes on 2 workers, and what it returned."""
    out = tmp_path_factory.mktemp("datasets") / "straight"
    return out, build_dataset(RECIPE, out, scenes=SCENES, quality="preview", workers=2)


def _killed_manifest_write(out):
    """Rewrite ``out``'s manifest with scenes.files.atomic_write_json in a process killed (SIGKILL)
    just before its rename; returns the temporary it leaves."""
    code = ("import os, signal, sys\n"
            "from scenes.files import atomic_write_json\n"
            "os.replace = lambda *names: os.kill(os.getpid(), signal.SIGKILL)\n"
            "atomic_write_json(sys.argv[1], {'format': 'half written'})\n")
    before = set(Path(out).iterdir())
    proc = subprocess.run([sys.executable, "-c", code, str(Path(out) / MANIFEST)], capture_output=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    (left,) = set(Path(out).iterdir()) - before
    return left


def _copy(straight, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(straight[0], dst)
    return dst


def test_threads_are_shared_out_among_the_workers():
    assert [thread_share(k, 2) for k in (1, 2, 3)] == [2, 1, 1]
    assert thread_share(2, 16) == 8 and thread_share(3, 16) == 5


@pytest.mark.slow
def test_a_run_writes_loadable_scenes_and_a_manifest_of_them(straight):
    out, run = straight
    assert (run.rendered, run.skipped, run.scenes, run.failed_piles) == (SCENES, 0, SCENES, ())
    assert run.workers == 2 and run.threads == thread_share(2, cores())
    assert 0 < run.render_seconds < run.seconds
    assert run.scenes_per_hour == pytest.approx(SCENES / run.render_seconds * 3600)
    manifest = read_manifest(out)
    assert manifest["quality"]["name"] == "preview" and manifest["recipe"]["seed"] == RECIPE.seed
    assert sorted(manifest["scenes"]) == [scene_name(k) for k in range(SCENES)] == ["000000", "000001", "000002"]
    assert sorted(p.name for p in (out / "scenes").iterdir()) == sorted(manifest["scenes"])
    for k in range(SCENES):
        entry, folder = manifest["scenes"][scene_name(k)], out / "scenes" / scene_name(k)
        assert entry["index"] == k and entry["seed"] == RECIPE.seed + k and entry["threads"] == run.threads
        assert entry["scene_sha256"] == hashlib.sha256((folder / "scene.json").read_bytes()).hexdigest()
        scene = load_scene(folder)
        assert scene.recipe == RECIPE.replace(seed=RECIPE.seed + k) and len(scene.instances) == 4
        assert json.loads((folder / "scene.json").read_text())["renderer"]["variant"] == manifest["renderer"]["variant"]
        assert folder_matches(folder, entry["scene_sha256"])
    assert _staging(out) == []


@pytest.mark.slow
def test_scene_k_is_the_recipe_at_seed_plus_k_rendered_in_this_process(straight):
    from sim.scene_folder import render_scene, scene_files

    files = scene_files(render_scene(RECIPE.replace(seed=RECIPE.seed + 1), "preview"))
    folder = straight[0] / "scenes" / "000001"
    assert sorted(files) == sorted(p.name for p in folder.iterdir())
    for name, data in files.items():
        assert (folder / name).read_bytes() == data, name


def _children(pid):
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _alive(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="watches /proc")
def test_a_run_killed_mid_scene_resumes_to_the_scenes_of_a_straight_run(straight, recipe_file, tmp_path, capsys):
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "binpick", *_args(recipe_file, out, "--workers", "1")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    complete, saw_staging, workers = {}, False, []  # workers: the driver's children (pool, resource tracker)
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            workers = sorted(set(workers) | {p for p in _children(proc.pid) if _alive(p)})
            complete = read_manifest(out)["scenes"] if (out / MANIFEST).exists() else {}  # replaced atomically
            saw_staging = bool(complete) and bool(_staging(out))
            if saw_staging or len(complete) >= 2:  # scene 1 is being written, or scene 2 is rendering
                break
            time.sleep(0.001)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()
    # what the kill left: every scene marked complete is complete; the rest is not marked
    manifest = read_manifest(out)
    assert 1 <= len(manifest["scenes"]) < SCENES
    for name, entry in manifest["scenes"].items():
        assert folder_matches(out / "scenes" / name, entry["scene_sha256"]) and entry["scene_sha256"] == _hashes(
            straight[0])[name]
    t0 = time.monotonic()
    while any(_alive(p) for p in workers) and time.monotonic() - t0 < 10:
        time.sleep(0.05)
    assert workers and not any(_alive(p) for p in workers), "the pool's workers outlived their killed driver"
    kept = {name: (out / "scenes" / name).stat().st_ino for name in manifest["scenes"]}

    assert main(_args(recipe_file, out, "--workers", "2")) == 0
    summary = capsys.readouterr().out.strip().splitlines()
    n = len(kept)
    assert summary == [summary[0]] and f"{SCENES} scenes, {SCENES - n} rendered, {n} skipped (complete)" in summary[0]
    assert _hashes(out) == _hashes(straight[0]) and _staging(out) == []
    assert {name: (out / "scenes" / name).stat().st_ino for name in kept} == kept  # left as they were
    for name, digest in _hashes(out).items():
        assert folder_matches(out / "scenes" / name, digest)


@pytest.mark.slow
def test_folders_not_in_the_manifest_or_not_matching_it_are_rendered_again(straight, tmp_path):
    out = _copy(straight, tmp_path)
    manifest = json.loads((out / MANIFEST).read_text())
    del manifest["scenes"]["000001"]  # renamed into place, then killed before the manifest said so
    (out / MANIFEST).write_text(json.dumps(manifest))
    image = out / "scenes" / "000002" / "cam0_light0.npy"
    image.write_bytes(image.read_bytes()[:-4] + b"\0\0\0\0")  # modified since it was written
    (out / f"{STAGE_PREFIX}000002-stale").mkdir()  # a staging folder a killed run left
    (out / f"{STAGE_PREFIX}000002-stale" / "cam0_light0.npy").write_bytes(b"half")
    run = build_dataset(RECIPE, out, scenes=SCENES, quality="preview", workers=2)
    assert (run.rendered, run.skipped) == (2, 1)
    assert _hashes(out) == _hashes(straight[0]) and _staging(out) == []
    assert image.read_bytes() == (straight[0] / "scenes" / "000002" / "cam0_light0.npy").read_bytes()


@pytest.mark.slow
def test_a_manifest_temporary_left_by_a_kill_is_removed_and_the_dataset_resumes(straight, tmp_path):
    out = _copy(straight, tmp_path)
    left = _killed_manifest_write(out)
    assert MANIFEST_TEMP.fullmatch(left.name), left.name  # the pattern is atomic_write_json's naming
    run = build_dataset(RECIPE, out, scenes=SCENES, quality="preview")
    assert (run.rendered, run.skipped) == (0, SCENES) and run.render_seconds == 0 == run.scenes_per_hour
    assert not left.exists() and _hashes(out) == _hashes(straight[0])
    assert sorted(p.name for p in out.iterdir()) == [".lock", MANIFEST, "scenes"]
    for name in (".manifest.json.tmp", ".manifest.json.notes.tmp", ".manifest.json.k3_9xq2a.bak"):  # only those
        (out / name).write_text("mine")
        with pytest.raises(InputError, match=f"holds '{name}', not written by binpick dataset"):
            build_dataset(RECIPE, out, scenes=SCENES, quality="preview")
        assert (out / name).read_text() == "mine"
        (out / name).unlink()


def test_a_kill_during_the_first_manifest_write_leaves_a_folder_that_starts_anew(tmp_path):
    from sim.dataset import _locked

    out = tmp_path / "d"
    out.mkdir()
    (out / ".lock").touch()
    _killed_manifest_write(out)
    with _locked(out):
        assert sorted(p.name for p in out.iterdir()) == [".lock"]
    (out / "scenes").mkdir()
    _killed_manifest_write(out)
    with pytest.raises(InputError, match=r"holds scenes but no manifest.json; expected a dataset folder"):
        with _locked(out):
            pass


@pytest.mark.parametrize("content, message", [
    ("{\"format\": \"binpick-dat", r"manifest.json: unreadable \(Unterminated string"),
    ("[]", "manifest.json: a JSON list; expected the manifest binpick dataset writes"),
    ('{"format": "binpick-dataset", "format_version": 1, "recipe": {}, "quality": {}}',
     r"manifest.json: malformed \(TypeError"),
])
def test_a_corrupt_manifest_is_refused_in_one_line(recipe_file, tmp_path, capsys, content, message):
    import re

    (tmp_path / "d" / "scenes").mkdir(parents=True)
    (tmp_path / "d" / MANIFEST).write_text(content)
    assert main(_args(recipe_file, tmp_path / "d")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("binpick dataset: error: ") and re.search(message, err[0]), err


@pytest.mark.slow
def test_another_recipe_quality_or_a_busy_folder_is_refused_in_one_line(straight, tmp_path, capsys):
    out = straight[0]
    before = _hashes(out)
    other = tmp_path / "other.json"
    other.write_text(RECIPE.replace(seed=8).to_json())
    assert main(_args(other, out)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "recipe.seed is 8 here and 7 in the dataset; expected the recipe of the dataset" in err[0]
    assert main(["dataset", "--part", "holed_block", "--count", "4", "--seed", "7", "--scenes", "3",
                 "--quality", "fast", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--quality fast: the dataset" in err[0] and "expected --quality preview" in err[0]
    with open(out / ".lock") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        with pytest.raises(InputError, match="another binpick dataset run is working in it"):
            build_dataset(RECIPE, out, scenes=SCENES, quality="preview")
        left = _killed_manifest_write(out)  # the running one is rewriting its manifest
        with pytest.raises(InputError, match="another binpick dataset run is working in it"):
            build_dataset(RECIPE, out, scenes=SCENES, quality="preview")
        assert left.exists()  # the running one's: left alone
        left.unlink()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="holds 'notes.txt', not written by binpick dataset"):
        build_dataset(RECIPE, tmp_path / "mine", scenes=SCENES, quality="preview")
    assert _hashes(out) == before


@pytest.mark.slow
def test_a_pile_that_fails_its_checks_is_written_and_exits_1(tmp_path, capsys):
    recipe = tmp_path / "unsettled.json"
    recipe.write_text(json.dumps({"parts": [{"part": "holed_block", "count": 3}],
                                  "physics": {"max_sim_time": 0.05, "max_attempts": 1}}))
    out = tmp_path / "d"
    assert main(["dataset", "--recipe", str(recipe), "--scenes", "1", "--quality", "preview", "--workers", "1",
                 "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == "binpick dataset: 1 pile failed the drop's checks on every attempt (written all the same): 000000"
    assert read_manifest(out)["scenes"]["000000"]["drop_ok"] is False and not load_scene(out / "scenes" / "000000").ok


@pytest.mark.parametrize("extra, message", [
    (["--scenes", "0"], "argument --scenes: 0 is not a positive integer"),
    (["--scenes", "2", "--workers", "0"], "argument --workers: 0 is not a positive integer"),
    (["--scenes", "2", "--ray", ""], "argument --ray: an empty address"),
])
def test_bad_arguments_exit_2_in_one_line(tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit) as exc:
        main(["dataset", "--count", "3", "--out", str(tmp_path / "d"), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and len(err) == 1 and message in err[0]


@pytest.mark.slow
def test_the_rate_counts_the_rendering_alone(straight, tmp_path, monkeypatch):
    """render_seconds runs from the tasks' submission to the last scene stored: not the runner's
    start, nor the checks of the complete scenes, nor the BOP export. Here a runner that takes
    0.3 s to start and hands back the straight run's scene 2 after 0.2 s, and an export of 0.5 s."""
    import sim.bop
    import sim.dataset
    from sim.dataset_tasks import RenderedScene
    from sim.scene_folder import SCENE_FILES

    class Runner:  # what sim.dataset_tasks.PoolRunner is to build_dataset
        workers = threads = 1

        def __init__(self, tasks, workers):
            time.sleep(0.3)
            self.tasks = list(tasks)

        def __iter__(self):
            return self

        def __next__(self):
            if not self.tasks:
                raise StopIteration
            task = self.tasks.pop(0)
            time.sleep(0.2)
            folder = straight[0] / "scenes" / scene_name(task.index)
            return RenderedScene(task.index, task.recipe.seed, {n: (folder / n).read_bytes() for n in SCENE_FILES},
                                 0.2, 0.2, 1)

        def close(self):
            pass

    out = _copy(straight, tmp_path)
    manifest = json.loads((out / MANIFEST).read_text())
    del manifest["scenes"]["000002"]
    (out / MANIFEST).write_text(json.dumps(manifest))
    monkeypatch.setattr(sim.dataset, "PoolRunner", Runner)
    monkeypatch.setattr(sim.bop, "export_bop", lambda dirs, bop: time.sleep(0.5) or {"scenes": []})
    run = build_dataset(RECIPE, out, scenes=SCENES, quality="preview", bop=True)
    assert (run.rendered, run.skipped) == (1, 2) and _hashes(out) == _hashes(straight[0])
    assert run.render_seconds >= 0.2 and run.seconds - run.render_seconds >= 0.8
    assert run.scenes_per_hour == pytest.approx(3600 / run.render_seconds)


@pytest.mark.slow
def test_bop_writes_the_completed_scenes_in_bop_layout(straight, tmp_path):
    out = _copy(straight, tmp_path)
    run = build_dataset(RECIPE, out, scenes=SCENES, quality="preview", bop=True)
    assert (run.rendered, run.skipped) == (0, SCENES)
    bop = out / "bop"
    assert sorted(p.name for p in (bop / "test").iterdir()) == ["000001", "000002", "000003"]
    marker = json.loads((bop / "binpick_bop.json").read_text())
    assert marker["scene_sha256"] == [_hashes(out)[scene_name(k)] for k in range(SCENES)]
    assert json.loads((bop / "models" / "models_info.json").read_text()).keys() == {"1"}
    gt = json.loads((bop / "test" / "000002" / "scene_gt.json").read_text())
    assert sorted(gt) == ["0", "1"] and len(gt["0"]) == 4
    assert sorted(p.name for p in out.iterdir()) == [".lock", "bop", MANIFEST, "scenes"]


def test_ray_missing_is_a_one_line_install_hint(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(MissingDependencyError, match=r"^--ray needs Ray, which is not installed: "
                                                     r"pip install 'binpick\[ray\]'$"):
        build_dataset(RECIPE, tmp_path / "d", scenes=1, quality="preview", ray="local")
    assert not (tmp_path / "d").exists()


def test_a_ray_address_where_nothing_answers_is_refused_at_once(tmp_path):
    pytest.importorskip("ray")
    with pytest.raises(InputError, match=r"^--ray 127.0.0.1:1: nothing answers at 127.0.0.1:1 \("):
        build_dataset(RECIPE, tmp_path / "d", scenes=1, quality="preview", ray="127.0.0.1:1")


@pytest.mark.slow
def test_a_local_ray_instance_renders_the_scenes_of_the_pool(straight, tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    run = build_dataset(RECIPE, out, scenes=2, quality="preview", workers=1, ray="local")
    assert (run.rendered, run.workers, run.threads) == (2, 1, cores())
    assert _hashes(out) == {k: v for k, v in _hashes(straight[0]).items() if k in ("000000", "000001")}
