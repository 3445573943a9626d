"""Scene recipes round-trip JSON exactly and refuse malformed input by name."""

import json

import pytest

from scenes.errors import InputError
from scenes.recipe import BinSpec, PartCount, PhysicsSettings, SceneRecipe


def test_json_round_trip_is_exact():
    recipe = SceneRecipe(
        parts=(PartCount("holed_block", 7), PartCount("/data/my part.stl", 3, "m", 7850.0)),
        seed=12345,
        bin=BinSpec(inner_size=(0.1 + 0.2, 1 / 3, 0.15), wall_thickness=0.0123456789012345),
        physics=PhysicsSettings(timestep=1 / 240, friction=0.7000000000000001, cone_friction=True),
    )
    again = SceneRecipe.from_json(recipe.to_json())
    assert again == recipe
    assert again.bin.inner_size[0] == 0.1 + 0.2
    assert again.to_json() == recipe.to_json()


def test_defaults_fill_missing_keys():
    recipe = SceneRecipe.from_dict({"parts": [{"part": "t_pipe", "count": 4}]})
    assert recipe.parts == (PartCount("t_pipe", 4, "mm"),)
    assert recipe.bin == BinSpec() and recipe.physics == PhysicsSettings()


def test_recipes_are_frozen_and_replace_copies():
    recipe = SceneRecipe()
    with pytest.raises(AttributeError):
        recipe.seed = 3  # type: ignore[misc]
    assert recipe.replace(seed=3).seed == 3 and recipe.seed == 0


@pytest.mark.parametrize("doc, message", [
    ({"parts": [{"part": "holed_block", "count": 0}]}, r"recipe.parts\[0\].count: 0; expected a positive integer"),
    ({"parts": [{"part": "holed_block", "count": 2.5}]}, r"recipe.parts\[0\].count: 2.5; expected an integer"),
    ({"parts": [{"part": "holed_block", "cuont": 2}]}, r"recipe.parts\[0\]: unknown key 'cuont'"),
    ({"parts": []}, r"recipe.parts: expected a non-empty list"),
    ({"seed": "7"}, r"recipe.seed: '7'; expected an integer"),
    ({"seed": -1}, r"recipe.seed: -1; expected 0 to 9.22337e\+18"),
    ({"bin": {"inner_size": [0.3, 0.2]}}, r"recipe.bin.inner_size: \[0.3, 0.2\]; expected a list of 3 numbers"),
    ({"physics": {"timestep": 0.5}}, r"recipe.physics.timestep: 0.5; expected 0.0001 to 0.02 s"),
    ({"physics": {"timestep": 1e-300}}, r"recipe.physics.timestep: 1e-300; expected 0.0001 to 0.02 s"),
    ({"physics": {"solver_iterations": 10**11}}, r"solver_iterations: 100000000000; expected 1 to 1000"),
    ({"physics": {"friction": -1}}, r"recipe.physics.friction: -1.0; expected 0 to 5"),
    ({"bin": {"inner_size": [1e300, 0.2, 0.15]}}, r"recipe.bin.inner_size\[0\]: 1e\+300; expected 0.01 to 2 m"),
    ({"parts": [{"part": "t_pipe", "count": 100000}]}, r"100000 parts; expected at most 500"),
    ({"physics": {"cone_friction": 1}}, r"recipe.physics.cone_friction: 1; expected true or false"),
    ({"colour": "red"}, r"recipe: unknown key 'colour'"),
    ({"parts": [{"part": "t_pipe", "count": 1}, {"part": "t_pipe", "count": 2}]}, r"part 't_pipe' is listed twice"),
    ({"parts": [{"part": "t_pipe", "count": 1, "density": 1e6}]}, r"density: 1000000.0; expected 100 to 25000 kg/m\^3"),
    ({"version": 99}, r"recipe: version 99; expected 1"),
    ({"parts": [{"part": "x.stl", "count": 1, "units": "cm"}]}, r"units: 'cm'; expected 'mm' or 'm'"),
])
def test_malformed_recipes_are_refused_by_field(doc, message):
    with pytest.raises(InputError, match=message):
        SceneRecipe.from_json(json.dumps(doc))


def test_invalid_json_and_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"recipe: not valid JSON"):
        SceneRecipe.from_json("{parts: ")
    with pytest.raises(InputError, match=r"--recipe .*nope.json: not found"):
        SceneRecipe.load(tmp_path / "nope.json")


def test_builtin_recipes_load():
    from scenes.recipe import builtin_recipes

    assert "mixed" in builtin_recipes()
    recipe = SceneRecipe.load("mixed")
    assert len(recipe.parts) == 5 and recipe.instance_count == 28


def test_recipes_built_in_python_are_coerced_and_round_trip():
    import numpy as np

    recipe = SceneRecipe(parts=[PartCount("t_pipe", np.int64(3))], seed=np.int64(4),
                         bin=BinSpec(inner_size=[0.3, 0.2, 0.15], wall_thickness=np.float32(0.25)))
    assert recipe.parts == (PartCount("t_pipe", 3),) and type(recipe.seed) is int
    assert type(recipe.bin.wall_thickness) is float and isinstance(recipe.bin.inner_size, tuple)
    assert SceneRecipe.from_json(recipe.to_json()) == recipe
    with pytest.raises(InputError, match=r"recipe.part.count: '3'; expected an integer"):
        PartCount("t_pipe", "3")
    with pytest.raises(InputError, match=r"recipe.seed: 1.5; expected an integer"):
        SceneRecipe(seed=1.5)


def test_unreadable_recipe_files_are_refused(tmp_path):
    binary = tmp_path / "noise.json"
    binary.write_bytes(bytes(range(128, 256)))
    with pytest.raises(InputError, match=r"cannot be read as UTF-8 text"):
        SceneRecipe.load(binary)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000)
    with pytest.raises(InputError, match=r"nested too deeply|not valid JSON"):
        SceneRecipe.load(deep)


def test_mesh_paths_in_a_recipe_are_relative_to_the_recipe(tmp_path, monkeypatch):
    folder = tmp_path / "project"
    folder.mkdir()
    (folder / "r.json").write_text(json.dumps({"parts": [{"part": "meshes/box.stl", "count": 2}]}))
    monkeypatch.chdir(tmp_path)
    recipe = SceneRecipe.load(folder / "r.json")
    assert recipe.parts[0].part == str((folder / "meshes" / "box.stl").resolve())
