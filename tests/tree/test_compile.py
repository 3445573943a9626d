"""Compiling a tree end to end: deterministic, round-trips through its file, refuses a tree of
another part or rig, and gives clear errors."""

import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from scenes.errors import InputError
from scenes.part import make_part
from scenes.recipe import RigSpec
from tree.apparent import Sensor
from tree.compile import compile_tree
from tree.tree_file import load_tree, save_tree

SETTINGS = {"samples": 4, "range_subdivisions": 0}


@pytest.fixture(scope="module")
def sensor():
    s = Sensor.from_rig(RigSpec())
    return Sensor(s.light_dirs, 0.001, s.distance)  # coarser pixels: a quick compile


@pytest.fixture(scope="module")
def stepped():
    """An L-shaped block: a step and faces that shadow each other."""
    a = trimesh.creation.box((0.05, 0.03, 0.015))
    b = trimesh.creation.box((0.025, 0.03, 0.015))
    b.apply_translation((0.0125, 0, 0.015))
    return make_part(a.union(b), name="step", source="test")


@pytest.fixture(scope="module")
def tree(stepped, sensor):
    return compile_tree(stepped, sensor, **SETTINGS)


def test_a_compiled_tree_is_whole(tree):
    st = tree.stats
    assert st["attitudes"] >= 3 and st["attitudes"] <= st["shape_groups"]
    assert sum(len(g["members"]) for g in tree.groups) == 60
    # every class of attitudes is reached by exactly one leaf, or named in an ambiguous one
    reached = [a for n in tree.root.nodes() if n.kind in ("leaf", "ambiguous") for a in n.attitudes]
    classes = {g["class"] for g in tree.groups if g["representative"] is not None}
    assert sorted(reached) == sorted(classes) and st["classes"] == len(classes)
    for n in tree.root.nodes():
        if n.kind == "split":
            assert n.margin >= 0.05 and n.rule in st["rules_adopted"] and len(n.children) == 2
    for a in tree.attitudes:
        assert np.allclose(a.R_cam_obj @ a.R_cam_obj.T, np.eye(3)) and a.observations >= 1


def test_compiling_twice_gives_the_identical_file(tree, stepped, sensor, tmp_path):
    again = compile_tree(stepped, sensor, **SETTINGS)
    a, b = save_tree(tree, tmp_path / "a.json"), save_tree(again, tmp_path / "b.json")
    assert a.read_bytes() == b.read_bytes()
    loaded = load_tree(a)
    assert json.dumps(loaded.to_dict()["root"]) == json.dumps(tree.to_dict()["root"])
    assert loaded.to_dict()["attitudes"] == tree.to_dict()["attitudes"]
    assert json.dumps(loaded.to_dict()) == json.dumps(tree.to_dict())


def test_the_cache_serves_a_tree_and_a_damaged_one_is_compiled_again(stepped, sensor, tmp_path, monkeypatch):
    from tree.compile import cached_tree

    monkeypatch.setenv("BINPICK_CACHE_DIR", str(tmp_path))
    first, hit = cached_tree(stepped, sensor, **SETTINGS)
    assert not hit
    second, hit = cached_tree(stepped, sensor, **SETTINGS)
    assert hit and json.dumps(second.to_dict()) == json.dumps(first.to_dict())
    (cached,) = (tmp_path / "trees").glob("step-*.json")
    cached.write_text('{"schema": "binpick.tree/1", "sensor": []}')
    third, hit = cached_tree(stepped, sensor, **SETTINGS)
    assert not hit and json.dumps(third.to_dict()) == json.dumps(first.to_dict())


def test_a_tree_of_another_part_or_rig_is_refused(tree, stepped, sensor, tmp_path):
    tree.check(stepped, sensor)
    cube = make_part(trimesh.creation.box((0.04, 0.04, 0.04)), name="cube", source="test")
    with pytest.raises(InputError, match="compiled for part 'step'.*not 'cube'"):
        tree.check(cube, sensor)
    other = Sensor.from_rig(RigSpec(light_zenith_deg=30.0))
    with pytest.raises(InputError, match="another sensor \\(light_dirs"):
        tree.check(stepped, Sensor(other.light_dirs, sensor.pixel, sensor.distance))
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "binpick.tree/0"}')
    with pytest.raises(InputError, match="schema 'binpick.tree/0'; expected 'binpick.tree/1'"):
        load_tree(bad)
    bad.write_text("{")
    with pytest.raises(InputError, match="not JSON"):
        load_tree(bad)
    with pytest.raises(InputError, match="no such tree file"):
        load_tree(tmp_path / "missing.json")


def test_a_part_the_sensor_cannot_see_gives_a_clear_error(sensor):
    # a needle 0.2 mm thin and 10 mm long: never 20 detectable pixels of 1 mm from any direction
    needle = make_part(trimesh.creation.box((0.0002, 0.0002, 0.01)), name="needle", source="test")
    with pytest.raises(InputError, match="no usable attitude"):
        compile_tree(needle, sensor, **SETTINGS)


def test_binpick_compile_refuses_bad_arguments(tmp_path):
    run = lambda *a: subprocess.run([sys.executable, "-m", "binpick", "compile", *a],  # noqa: E731
                                    capture_output=True, text=True, timeout=120)
    p = run("--part", "holed_block", "--out", str(tmp_path / "nowhere" / "t.json"))
    assert p.returncode == 2 and "does not exist" in p.stderr and "Traceback" not in p.stderr
    p = run("--part", "holed_block", "--out", str(tmp_path))
    assert p.returncode == 2 and "a folder" in p.stderr
    p = run("--part", "no_such_part", "--out", str(tmp_path / "t.json"))
    assert p.returncode == 2 and "no_such_part" in p.stderr


def test_an_l5_compare_node_round_trips_and_a_malformed_one_is_refused(tree):
    import dataclasses

    from tree.rules import Node
    from tree.tree_file import Tree

    leaves = tuple(Node("leaf", (a,)) for a in tree.root.attitudes[:2])
    compare = Node("compare", tree.root.attitudes[:2], "L5", -1, float("nan"), 0.3, leaves, "measured")
    d = dataclasses.replace(tree, root=compare).to_dict()
    back = Tree.from_dict(json.loads(json.dumps(d)))
    assert back.root.kind == "compare" and back.root.rule == "L5" and len(back.root.children) == 2
    d["root"]["children"] = d["root"]["children"][:1]
    with pytest.raises(InputError, match="node of kind 'compare' with 1 children"):
        Tree.from_dict(d)
