"""BOP export (sim/bop.py): models_info (size in mm, the part's symmetries as BOP lists them), and
an export that holds one scene at a time and writes what it wrote with every scene loaded."""

import hashlib
import json
import weakref
from pathlib import Path

import numpy as np
import pytest

from scenes.library import load_part
from scenes.recipe import PartCount, SceneRecipe
from sim.bop import MARKER, export_bop, models_info


def test_models_info_lists_the_symmetries_in_millimetres():
    c4 = models_info(load_part("knob_plate"))
    assert len(c4["symmetries_discrete"]) == 3  # C4: three turns besides the identity
    for flat in c4["symmetries_discrete"]:
        T = np.array(flat).reshape(4, 4)
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3)) and np.allclose(T[:3, 3], 0) and T[3, 3] == 1
    round_part = models_info(load_part("flanged_cylinder"))
    (axis,) = round_part["symmetries_continuous"]
    assert np.isclose(np.linalg.norm(axis["axis"]), 1.0) and axis["offset"] == [0.0, 0.0, 0.0]
    part = load_part("holed_block")
    block = models_info(part)
    assert block["diameter"] == np.float64(part.diameter * 1e3) and 70 < block["diameter"] < 80  # mm
    assert np.allclose([block["size_x"], block["size_y"], block["size_z"]], part.extents_mm)
    assert "symmetries_discrete" not in block and "symmetries_continuous" not in block


RECIPE = SceneRecipe(parts=(PartCount("holed_block", 2), PartCount("knob_plate", 2)), seed=11)
# The export of RECIPE's scenes at seeds 11, 12, 13 (preview), recorded with sim.bop as it was before it
# went scene by scene (it loaded every scene first): the scenes, the libraries that encode PNG and PLY,
# and _tree_digest of what it wrote.
BEFORE = {"scene_sha256": ["8dd1af63e8a25ca7eed5593845bab712f4c730130fa73879b46da74ef41e13cf",
                          "0b036e027ef3dd4d4099e6a602360b57249a00064da82a94b56143f1a8240355",
                          "2f0c49f51a46f799a49735b7d32b40bbe4963ed7b6c1a12bf2041377e724068a"],
          "opencv": "5.1.0", "trimesh": "5.2.5",
          "export_sha256": "86bf69a982edf915300955bb6b437a64905895f90e38385a78977914b2d5548d"}


@pytest.fixture(scope="module")
def scene_dirs(tmp_path_factory):
    from sim.scene_folder import render_scene, write_scene

    root = tmp_path_factory.mktemp("bop_scenes")
    return [write_scene(render_scene(RECIPE.replace(seed=RECIPE.seed + k), "preview"), root / f"scene{k}")
            for k in range(3)]


def _tree_digest(folder):
    """SHA-256 over every file of an export, by relative path, but its marker (which names the
    scene folders' absolute paths)."""
    digest = hashlib.sha256()
    for path in sorted(p for p in Path(folder).rglob("*") if p.is_file() and p.name != MARKER):
        digest.update(f"{path.relative_to(folder)}\0".encode() + hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


@pytest.mark.slow
def test_the_export_holds_one_scene_at_a_time(scene_dirs, tmp_path, monkeypatch):
    import sim.scene_folder

    load, loaded = sim.scene_folder.load_scene, []

    def load_scene(path):
        assert all(ref() is None for ref in loaded), f"{path}: loaded while an earlier scene is still held"
        scene = load(path)
        loaded.append(weakref.ref(scene))
        return scene

    monkeypatch.setattr(sim.scene_folder, "load_scene", load_scene)
    summary = export_bop(scene_dirs, tmp_path / "bop")
    assert len(loaded) == 2 * len(scene_dirs) and all(ref() is None for ref in loaded)  # checked, then written
    assert summary["obj_ids"] == {"holed_block": 1, "knob_plate": 2}
    assert sorted(p.name for p in (tmp_path / "bop" / "test").iterdir()) == ["000001", "000002", "000003"]


@pytest.mark.slow
def test_the_export_writes_the_bytes_it_wrote_with_every_scene_loaded(scene_dirs, tmp_path):
    import cv2
    import trimesh

    summary = export_bop(scene_dirs, tmp_path / "bop")
    assert json.loads((tmp_path / "bop" / MARKER).read_text()) == summary == {
        "format": "bop", "scenes": [str(d) for d in scene_dirs], "scene_sha256": summary["scene_sha256"],
        "obj_ids": {"holed_block": 1, "knob_plate": 2}, "depth_scale": 0.1, "results": 0}
    here = {"scene_sha256": summary["scene_sha256"], "opencv": cv2.__version__, "trimesh": trimesh.__version__}
    if here != {k: BEFORE[k] for k in here}:
        pytest.skip(f"the reference was recorded from other scenes or with other libraries: {BEFORE}; here {here}")
    assert _tree_digest(tmp_path / "bop") == BEFORE["export_sha256"]
