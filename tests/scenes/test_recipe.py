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
    ({"seed": -1}, r"recipe.seed: -1; expected a non-negative integer"),
    ({"bin": {"inner_size": [0.3, 0.2]}}, r"recipe.bin.inner_size: \[0.3, 0.2\]; expected a list of 3 numbers"),
    ({"physics": {"timestep": 0.5}}, r"recipe.physics.timestep: 0.5; expected at most 0.02 s"),
    ({"physics": {"cone_friction": 1}}, r"recipe.physics.cone_friction: 1; expected true or false"),
    ({"colour": "red"}, r"recipe: unknown key 'colour'"),
    ({"parts": [{"part": "t_pipe", "count": 1}, {"part": "t_pipe", "count": 2}]}, r"part 't_pipe' is listed twice"),
    ({"parts": [{"part": "t_pipe", "count": 1, "density": 1e6}]}, r"density: 1000000.0; expected 100-25000 kg/m\^3"),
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
