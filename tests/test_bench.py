"""binpick bench: one small run end to end, its report checked against the saved poses and the
scenes' ground truth; the report folder's safety; --compare; the progress bars."""

import io
import json

import pytest

from binpick.bench import Settings, load_report, run_bench
from binpick.bench_cli import compare_reports
from binpick.cli import main
from binpick.progress import Progress
from scenes.errors import InputError
from sim.score import OUTCOMES

SMALL = dict(scenes=1, count=4, quality="fast", picks=1, pick_quality="fast", tree_samples=8)


@pytest.fixture(scope="module")
def bench(tmp_path_factory, default_trees):
    import os

    from scenes.library import load_part
    from scenes.recipe import RigSpec
    from tree.apparent import Sensor
    from tree.compile import cache_key
    from tree.tree_file import save_tree

    root = tmp_path_factory.mktemp("bench")
    # a warm tree cache, as a second run finds it: the session's tree (the same settings) saved where the bench looks
    key = cache_key(load_part("holed_block"), Sensor.from_rig(RigSpec()), samples=SMALL["tree_samples"])[:20]
    save_tree(default_trees["holed_block"], root / "cache" / "trees" / f"holed_block-{key}.json")
    old = os.environ.get("BINPICK_CACHE_DIR")
    os.environ["BINPICK_CACHE_DIR"] = str(root / "cache")
    try:
        report = run_bench(Settings(**SMALL), root / "report", work=root / "work")
    finally:
        if old is None:
            del os.environ["BINPICK_CACHE_DIR"]
        else:
            os.environ["BINPICK_CACHE_DIR"] = old
    return root, report


@pytest.mark.slow
def test_report_numbers_are_those_of_the_saved_poses_scored_again(bench):
    from scenes.library import load_part
    from sim.scene_folder import load_scene
    from sim.score import load_poses, pool_scores, score_scene

    root, report = bench
    assert report == load_report(root / "report")  # what was returned is what was written
    (row,) = report["scenes"]
    scene = load_scene(row["folder"])
    part = load_part("holed_block")
    doc = load_poses(root / "report" / row["poses"], row["folder"])
    pooled = pool_scores([score_scene(scene, doc, {"holed_block": part})], "holed_block")
    rec = report["recognition"]["holed_block"]
    assert rec["AR"] == pytest.approx(pooled["AR"])
    assert rec["correct"] == pooled["correct"] and rec["detections"] == len(doc["detections"]) == row["detections"]
    # the targets are the instances at least half visible, counted from the ground truth
    assert rec["targets"] == sum(i.visible_fraction[0] >= 0.5 for i in scene.instances)
    assert row["instances"] == len(scene.instances) == 4
    assert report["settings"]["count"] == 4 and report["machine"]["cores"] >= 1 and report["renderer"]
    assert report["parts"]["holed_block"]["tree"]["cached"]  # the warm cache was read


@pytest.mark.slow
def test_report_page_shows_every_figure_and_the_numbers(bench):
    import cv2

    root, report = bench
    assert set(report["figures"]) == {"maps.png", "steps.png", "accuracy.png", "errors.png", "picks.png",
                                      "picks-seen.png"}
    page = (root / "report" / "index.html").read_text()
    for name in report["figures"]:
        img = cv2.imread(str(root / "report" / "figures" / name))
        assert img is not None and img.shape[0] > 100 and img.shape[1] > 300
        assert f'src="figures/{name}"' in page
    assert f"{report['recognition']['holed_block']['AR']:.3f}" in page
    # every target counted once, by where it was found or lost
    r = report["recognition"]["holed_block"]
    assert sum(r["outcomes"].values()) == r["targets"] and r["outcomes"]["found"] == r["found"]
    assert " / ".join(str(r["outcomes"][o]) for o in OUTCOMES) in page


@pytest.mark.slow
def test_picks_are_made_on_the_first_scenes_pile_and_accounted_for(bench):
    import numpy as np

    from sim.scene_folder import load_scene

    _, report = bench
    p = report["picking"]["holed_block"]
    assert p["attempts"] == len(p["steps"]) == sum(p["reasons"].values()) <= SMALL["picks"]
    assert p["successes"] == sum(s["reason"] == "picked" for s in p["steps"])
    first = p["steps"][0]
    assert first["target"] >= 0, first  # the policy found a part to pick
    pile = {i.id: i.T_world_obj for i in load_scene(report["scenes"][0]["folder"]).instances}
    assert np.allclose(first["target_pose"], pile[first["target"]], atol=1e-9)  # the scene's own pile


@pytest.mark.slow
def test_a_rerun_reads_the_scenes_back_and_replaces_the_report(bench, monkeypatch, tmp_path):
    import shutil

    root, first = bench
    out = tmp_path / "report"
    shutil.copytree(root / "report", out)
    (out / "figures" / "stale.png").write_bytes(b"")
    monkeypatch.setenv("BINPICK_CACHE_DIR", str(root / "cache"))
    again = run_bench(Settings(**{**SMALL, "picks": 0}), out, work=root / "work")
    assert again["scenes"][0]["render_s"] is None  # read back, not rendered
    assert again["recognition"]["holed_block"]["AR"] == first["recognition"]["holed_block"]["AR"]
    assert load_report(out)["settings"]["picks"] == 0 and again["picking"] == {}
    assert not {"picks.png", "picks-seen.png"} & set(again["figures"]) and (out / "index.html").exists()
    assert not (out / "figures" / "stale.png").exists()  # nothing of the earlier report lingers


@pytest.mark.slow
def test_a_part_from_a_mesh_file_runs_through_the_bench(tmp_path, monkeypatch):
    from scenes.library import load_part
    from sim.scene_folder import load_scene

    mesh = load_part("holed_block").mesh.copy()
    mesh.apply_scale(1000.0)  # metres -> the file's millimetres
    path = tmp_path / "my block.stl"
    mesh.export(path)
    monkeypatch.setenv("BINPICK_CACHE_DIR", str(tmp_path / "cache"))
    report = run_bench(Settings(parts=(str(path),), scenes=1, count=2, quality="preview", picks=0, tree_samples=4,
                                figures=False), tmp_path / "report", work=tmp_path / "work")
    (row,) = report["scenes"]
    assert row["part"] == "my_block" and list(report["recognition"]) == ["my_block"]
    scene = load_scene(row["folder"])
    assert report["recognition"]["my_block"]["targets"] == sum(i.visible_fraction[0] >= 0.5 for i in scene.instances)
    assert report["recognition"]["my_block"]["detections"] == row["detections"]


def test_scenes_kept_inside_the_report_folder_are_refused(tmp_path):
    with pytest.raises(InputError, match="--work .*inside --out"):
        run_bench(Settings(), tmp_path / "report", work=tmp_path / "report" / "scenes")
    assert not (tmp_path / "report").exists()


def test_an_interrupted_run_leaves_the_earlier_report_as_it_was(tmp_path, monkeypatch):
    import binpick.bench as bench_module

    out = tmp_path / "report"
    out.mkdir()
    earlier = json.dumps({"format": bench_module.REPORT_FORMAT, "settings": {}})
    (out / "report.json").write_text(earlier)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(bench_module, "_trees", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_bench(Settings(), out, work=tmp_path / "work")
    assert (out / "report.json").read_text() == earlier
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]  # no partial folder left


def test_a_folder_of_other_files_is_refused_before_any_work(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(InputError, match="--out .*mine: holds files but no binpick bench report"):
        run_bench(Settings(), out, work=tmp_path / "work")
    assert (out / "notes.txt").read_text() == "keep me" and not (tmp_path / "work").exists()


def test_compare_names_the_settings_and_the_numbers_that_changed():
    a = {"format": "binpick.bench/1", "settings": {"count": 20, "seed": 1}, "machine": {"cores": 2},
         "renderer": "llvm_ad_mono", "seconds": 100.0,
         "recognition": {"holed_block": {"AR": 0.5, "targets": 10, "attitude_right": None}},
         "picking": {"holed_block": {"successes": 3, "steps": [{"reason": "picked"}]}}, "timings": {"scenes_s": 50.0}}
    b = json.loads(json.dumps(a))
    b["settings"]["seed"] = 2
    b["recognition"]["holed_block"]["AR"] = 0.625
    b["recognition"]["holed_block"]["attitude_right"] = 0.5
    lines = compare_reports(a, b)
    assert lines[0] == "not like for like:" and "settings seed: 1 -> 2" in lines
    assert "  recognition.holed_block.AR: 0.5 -> 0.625 (+0.125)" in lines
    assert "  recognition.holed_block.attitude_right: none -> 0.5" in lines
    assert "2 numbers changed, 4 the same:" in lines
    assert compare_reports(a, a) == ["no number changed (6 compared)"]


def test_progress_off_a_terminal_writes_a_line_per_step_with_the_time_left():
    stream = io.StringIO()
    with Progress("scenes", 4, stream=stream) as bar:
        bar.step("first")
        bar.step("second")
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("scenes") and "0/4" in lines[0]
    assert "2/4" in lines[2] and "left" in lines[2] and lines[2].endswith("second")


@pytest.mark.parametrize("args, message", [
    (["--scenes", "0"], "argument --scenes: 0 is not a positive integer"),
    (["--part", "no_such_part", "--out", "{tmp}/r"], "no_such_part"),
    (["--compare", "{tmp}/a.json", "{tmp}/b.json"], "--compare .*a.json: cannot be read"),
    (["--compare", "{tmp}/junk.json", "{tmp}/junk.json"], "--compare .*junk.json: not a binpick bench report"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    import re

    (tmp_path / "junk.json").write_text('{"format": "something else"}')
    try:
        code = main(["bench"] + [a.replace("{tmp}", str(tmp_path)) for a in args])
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(message, err), err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_compare_of_a_report_with_itself_changes_nothing(bench, capsys):
    root, _ = bench
    assert main(["bench", "--compare", str(root / "report"), str(root / "report" / "report.json")]) == 0
    assert capsys.readouterr().out.startswith("no number changed")


def test_a_trace_reads_as_the_rules_applied():
    from binpick.report import trace_text

    trace = [{"node": "split", "rule": "L2", "component": 1, "value": 0.0182, "threshold": 0.0262, "went": "below"},
             {"node": "guess", "rule": "L5", "scores": {"S2": 0.22, "S8": 0.28, "S3": None}, "chose": "S8"},
             {"step": "determination", "candidates": 8, "way": "brothers+A6", "chosen": 0, "rule": "A4"},
             {"step": "verification", "mode": "sweep", "hypotheses": 206, "chosen_attitude": "S2",
              "kept_tree": False, "score": 0.535, "runner_up": 0.21}]
    assert trace_text(trace) == (
        "Its trace: L2 sent it below its threshold (0.0182 against 0.0262); L5's edge supports (S2 0.22, S8 0.28) "
        "chose S8 without a decisive margin; the direction and rotation came from A4 and the attitude's choice "
        "brothers+A6 among 8 candidates; the verification (sweep) tried 206 hypotheses and kept S2 (not the "
        "tree's answer), verification score 0.54, runner-up 0.21.")
    assert trace_text([]) == ""
