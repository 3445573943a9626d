"""The binpick command: output files, exit statuses and one-line errors."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from binpick.cli import main


def run(*args):
    proc = subprocess.run([sys.executable, "-m", "binpick", *args], capture_output=True, text=True)
    return proc.returncode, proc.stdout, proc.stderr


def test_parts_lists_the_library(capsys):
    assert main(["parts"]) == 0
    out = capsys.readouterr().out
    for name in ("holed_block", "l_bracket", "t_pipe", "flanged_cylinder", "knob_plate"):
        assert name in out
    assert "60.0 x 40.0 x 24.0" in out and "continuous" in out and "C4" in out


def test_drop_writes_recipe_poses_and_preview(tmp_path):
    out = tmp_path / "drop"
    code, stdout, stderr = run("drop", "--count", "6", "--seed", "2", "--out", str(out))
    assert code == 0, stderr
    assert "Traceback" not in stderr and "WARNING" not in stderr and "ERROR" not in stderr
    assert sorted(p.name for p in out.iterdir()) == ["poses.json", "preview.png", "recipe.json"]
    poses = json.loads((out / "poses.json").read_text())
    assert len(poses["instances"]) == 6 and poses["checks"]["ok"]
    assert poses["parts"]["holed_block"]["symmetry"]["label"] == "none"
    assert len(poses["parts"]["holed_block"]["mesh_sha256"]) == 64
    assert (out / "preview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*partial"))
    # a rerun into its own earlier output replaces it
    assert run("drop", "--count", "6", "--seed", "2", "--out", str(out))[0] == 0
    assert json.loads((out / "poses.json").read_text()) == poses


@pytest.mark.parametrize("args, message", [
    (["drop", "--count", "0"], "argument --count: 0 is not a positive integer"),
    (["drop", "--count", "many"], "argument --count: 'many' is not an integer"),
    (["drop", "--seed", "-3"], "argument --seed: -3 is not a seed >= 0"),
    (["drop", "--part", "sprocket"], "--part 'sprocket': not a built-in part"),
    (["drop", "--part", "missing/part.stl"], "part.stl: not found"),
    (["drop", "--units", "inch"], "argument --units: invalid choice: 'inch'"),
    (["drop", "--density", "-5"], "argument --density: -5 is outside 100-25000 kg/m^3"),
    (["drop", "--recipe", "missing.json"], "--recipe missing.json: not found"),
    (["bake"], "invalid choice: 'bake'"),
    (["scene", "--quality", "ultra"], "argument --quality: invalid choice: 'ultra'"),
    (["scene", "--count", "0"], "argument --count: 0 is not a positive integer"),
    (["scene", "--recipe", "missing.json"], "--recipe missing.json: not found"),
    (["pick", "--policy", "greedy"], "argument --policy: invalid choice: 'greedy'"),
    (["pick", "--bins", "0"], "argument --bins: 0 is not a positive integer"),
    (["pick", "--gripper", "magnet"], "argument --gripper: invalid choice: 'magnet'"),
    (["recognize", "s", "--tree", "t.json", "--out", "p.json", "--min-score", "1.5"],
     "argument --min-score: 1.5 is not from 0 to 1"),
    (["recognize", "s", "--tree", "t.json", "--out", "p.json", "--min-score", "high"],
     "argument --min-score: 'high' is not a number"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, message):
    if args[0] in ("drop", "scene"):
        args = args + ["--out", str(tmp_path / "o")]
    code, stdout, stderr = run(*args)
    assert code == 2
    assert message in stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    assert "Traceback" not in stderr
    assert not (tmp_path / "o").exists()


def test_recognize_help_gives_the_recognizers_own_minimum_score():
    from vision.recognize import MIN_SCORE

    code, stdout, _ = run("recognize", "--help")
    assert code == 0 and f"vision.recognize.MIN_SCORE, {MIN_SCORE:g};" in " ".join(stdout.split())


def test_drop_refuses_to_overwrite_a_foreign_folder(tmp_path):
    (tmp_path / "mine.txt").write_text("keep me")
    code, _, stderr = run("drop", "--count", "2", "--out", str(tmp_path))
    assert code == 2 and "holds 'mine.txt', not written by binpick" in stderr
    assert (tmp_path / "mine.txt").read_text() == "keep me"


def test_drop_keeps_user_files_added_to_an_earlier_output(tmp_path):
    out = tmp_path / "o"
    assert run("drop", "--count", "2", "--out", str(out))[0] == 0
    (out / "notes.txt").write_text("mine")
    code, _, stderr = run("drop", "--count", "2", "--seed", "1", "--out", str(out))
    assert code == 2 and "holds 'notes.txt'" in stderr
    assert (out / "notes.txt").read_text() == "mine" and (out / "poses.json").exists()


@pytest.mark.parametrize("where, message", [
    (".", "is the current folder or holds it"),
    ("afile/out", "cannot create a folder there"),
    ("/proc/binpick_out", "cannot create a folder there"),
])
def test_unwritable_out_is_refused_before_any_work(tmp_path, where, message):
    (tmp_path / "afile").write_text("x")
    proc = subprocess.run([sys.executable, "-m", "binpick", "drop", "--count", "2", "--out", where],
                          capture_output=True, text=True, cwd=tmp_path,
                          env={**__import__("os").environ, "PYTHONPATH": str(Path(__file__).parents[1])})
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_every_subcommand_has_help():
    for args in (["--help"], ["parts", "--help"], ["drop", "--help"]):
        code, stdout, _ = run(*args)
        assert code == 0 and "usage: binpick" in stdout


def test_drop_that_fails_its_checks_exits_1_and_keeps_the_evidence(tmp_path):
    recipe = tmp_path / "r.json"
    recipe.write_text(json.dumps({"parts": [{"part": "holed_block", "count": 3}],
                                  "physics": {"max_sim_time": 0.05, "max_attempts": 1}}))
    code, stdout, stderr = run("drop", "--recipe", str(recipe), "--out", str(tmp_path / "o"))
    assert code == 1
    assert "failed its checks on every attempt: attempt 0: not settled" in stderr
    assert json.loads((tmp_path / "o" / "poses.json").read_text())["checks"]["ok"] is False


def test_files_added_to_out_during_a_run_survive(tmp_path, monkeypatch):
    """Only the files binpick writes are replaced; a mount point or a folder others write
    into keeps everything else."""
    import sim.drop

    out = tmp_path / "o"
    out.mkdir()
    real_drop = sim.drop.drop

    def drop_and_meddle(*args, **kwargs):
        (out / "written_meanwhile.txt").write_text("keep")
        return real_drop(*args, **kwargs)

    monkeypatch.setattr(sim.drop, "drop", drop_and_meddle)
    assert main(["drop", "--count", "2", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["poses.json", "preview.png", "recipe.json",
                                                     "written_meanwhile.txt"]


def test_scene_refuses_a_foreign_folder_before_rendering(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    code, stdout, stderr = run("scene", "--count", "2", "--quality", "preview", "--out", str(out))
    assert code == 2 and "expected a new, empty or earlier binpick output folder" in stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_pick_clears_a_bin_with_the_oracle_and_writes_its_numbers(tmp_path):
    out = tmp_path / "pick.json"
    code, stdout, stderr = run("pick", "--policy", "oracle", "--count", "2", "--bins", "1", "--out", str(out))
    assert code == 0, stderr
    doc = json.loads(out.read_text())
    assert doc["policy"] == "oracle" and doc["episodes"][0]["seed"] == 0
    assert doc["successes"] == sum(e["picked"] for e in doc["episodes"]) <= 2
    assert doc["attempts"] == doc["successes"] + sum(v for k, v in doc["reasons"].items() if k != "picked")
    assert f"{doc['successes']} of {doc['attempts']} picks succeeded" in stdout
