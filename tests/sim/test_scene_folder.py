"""The scene folder: what is written, that it reads back, that it is refused when broken."""

import hashlib
import json
import shutil
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from scenes.errors import InputError
from scenes.recipe import PartCount, SceneRecipe
from sim.scene_folder import SCENE_FILES, load_scene, render_scene, write_scene

RECIPE = SceneRecipe(parts=(PartCount("holed_block", 5),), seed=11)


@pytest.fixture(scope="module")
def scene():
    return render_scene(RECIPE, "preview")


@pytest.fixture(scope="module")
def folder(scene, tmp_path_factory):
    return write_scene(scene, tmp_path_factory.mktemp("scenes") / "s")


def test_folder_holds_the_documented_files(folder):
    assert sorted(p.name for p in folder.iterdir()) == sorted(SCENE_FILES)
    manifest = json.loads((folder / "scene.json").read_text())
    assert manifest["quality"] == {"name": "preview", "width": 160, "height": 120, "spp": 16, "max_depth": 3,
                                   "sampler": "ldsampler", "passes": 1}
    from sim.backend import mitsuba

    assert manifest["renderer"]["variant"] == mitsuba()[1] and manifest["renderer"]["integrator"] == "path"
    assert len({s for row in manifest["renderer"]["seeds"] for s in row}) == 6
    assert np.load(folder / "cam0_light0.npy").dtype == np.float32
    assert (folder / "contact_sheet.png").read_bytes()[:4] == b"\x89PNG"


def test_folder_reads_back_equal(scene, folder):
    back = load_scene(folder)
    assert back.recipe == scene.recipe and back.quality == scene.quality
    assert np.array_equal(back.images, scene.images)
    for a, b in zip(back.truths, scene.truths):
        assert np.array_equal(a.depth, b.depth, equal_nan=True) and np.array_equal(a.normals, b.normals)
        assert np.array_equal(a.instances, b.instances) and np.array_equal(a.lit, b.lit)
        assert np.array_equal(a.visible_pixels, b.visible_pixels)
        assert np.array_equal(a.visible_fraction, b.visible_fraction)
    for a, b in zip(back.cameras, scene.cameras):
        assert np.array_equal(a.K, b.K) and np.array_equal(a.T_world_cam, b.T_world_cam)
    for a, b in zip(back.instances, scene.instances):
        assert np.array_equal(a.T_world_obj, b.T_world_obj) and np.array_equal(a.T_cam_obj, b.T_cam_obj)
        assert np.allclose(a.T_cam_obj[0], back.cameras[0].T_cam_world @ a.T_world_obj)
    assert back.ok and set(back.parts()) == {"holed_block"}


def test_cli_in_another_process_writes_the_same_bytes(folder, tmp_path):
    out = tmp_path / "again"
    proc = subprocess.run([sys.executable, "-m", "binpick", "scene", "--part", "holed_block", "--count", "5",
                           "--seed", "11", "--quality", "preview", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "rendered 5 parts" in proc.stdout
    for name in SCENE_FILES:
        assert (out / name).read_bytes() == (folder / name).read_bytes(), name


def _copy(folder, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(folder, dst)
    return dst


def test_missing_manifest_means_incomplete(folder, tmp_path):
    broken = _copy(folder, tmp_path)
    (broken / "scene.json").unlink()
    with pytest.raises(InputError, match="no scene.json, so the scene is incomplete"):
        load_scene(broken)


def test_modified_or_missing_files_are_refused(folder, tmp_path):
    broken = _copy(folder, tmp_path)
    data = bytearray((broken / "cam1_depth.npy").read_bytes())
    data[-1] ^= 0xFF
    (broken / "cam1_depth.npy").write_bytes(bytes(data))
    with pytest.raises(InputError, match="cam1_depth.npy does not match the checksum"):
        load_scene(broken)
    (broken / "cam0_light2.npy").unlink()
    with pytest.raises(InputError, match="cam0_light2.npy is missing"):
        load_scene(broken)


def test_malformed_manifests_and_non_folders_are_refused(folder, tmp_path):
    with pytest.raises(InputError, match="not a folder"):
        load_scene(tmp_path / "nowhere")
    broken = _copy(folder, tmp_path)
    (broken / "scene.json").write_text("{not json")
    with pytest.raises(InputError, match="scene.json: unreadable"):
        load_scene(broken)
    manifest = json.loads((folder / "scene.json").read_text())
    (broken / "scene.json").write_text(json.dumps({**manifest, "format_version": 99}))
    with pytest.raises(InputError, match="version 99; expected 'binpick-scene' version 1"):
        load_scene(broken)
    # a consistent folder whose arrays have the wrong shape
    wrong = np.zeros((3, 3), dtype=np.float32)
    np.save(broken / "cam0_light0.npy", wrong)
    files = dict(manifest["files"], **{"cam0_light0.npy": hashlib.sha256(
        (broken / "cam0_light0.npy").read_bytes()).hexdigest()})
    (broken / "scene.json").write_text(json.dumps({**manifest, "files": files}))
    with pytest.raises(InputError, match=r"cam0_light0.npy: float32 array of shape \(3, 3\); expected float32 \(120, 160\)"):
        load_scene(broken)


def test_an_interrupted_write_leaves_nothing_or_the_old_scene(scene, folder, tmp_path, monkeypatch):
    import sim.contact_sheet

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sim.contact_sheet, "contact_sheet", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_scene(scene, tmp_path / "new")
    assert list(tmp_path.iterdir()) == []
    old = _copy(folder, tmp_path)
    before = {p.name: p.read_bytes() for p in old.iterdir()}
    with pytest.raises(KeyboardInterrupt):
        write_scene(scene, old)
    assert {p.name: p.read_bytes() for p in old.iterdir()} == before
    load_scene(old)


def test_a_rewrite_interrupted_midway_never_looks_complete(scene, folder, tmp_path, monkeypatch):
    import os

    import scenes.files

    old = _copy(folder, tmp_path)
    real_replace, calls = os.replace, []

    def failing_replace(src, dst):
        if Path(dst).parent == old:  # moving a staged file into place (not a write inside the stage)
            calls.append(dst)
            if len(calls) > 5:
                raise KeyboardInterrupt
        real_replace(src, dst)

    monkeypatch.setattr(scenes.files.os, "replace", failing_replace)
    with pytest.raises(KeyboardInterrupt):
        write_scene(scene, old)
    assert len(calls) == 6 and not (old / "scene.json").exists()
    with pytest.raises(InputError, match="no scene.json, so the scene is incomplete"):
        load_scene(old)


@pytest.mark.parametrize("content, message", [
    (b"[]", "a JSON list; expected the object binpick scene writes"),
    (b"[" * 100000, "scene.json: unreadable"),
])
def test_odd_manifests_are_one_line_errors(folder, tmp_path, content, message):
    broken = _copy(folder, tmp_path)
    (broken / "scene.json").write_bytes(content)
    with pytest.raises(InputError, match=message):
        load_scene(broken)


def test_an_empty_array_file_is_refused(folder, tmp_path):
    broken = _copy(folder, tmp_path)
    (broken / "cam0_lit.npy").write_bytes(b"")
    manifest = json.loads((broken / "scene.json").read_text())
    manifest["files"]["cam0_lit.npy"] = hashlib.sha256(b"").hexdigest()
    (broken / "scene.json").write_text(json.dumps(manifest))
    with pytest.raises(InputError, match="cam0_lit.npy: not a .npy array"):
        load_scene(broken)
