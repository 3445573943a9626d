"""Scene recipes: what a scene is made of, as frozen dataclasses that round-trip JSON.

``SceneRecipe.from_json(recipe.to_json()) == recipe`` holds exactly: floats are written
with ``repr`` and read back bit for bit. ``from_dict`` refuses unknown keys, wrong types
and out-of-range values with an :class:`~scenes.errors.InputError` naming the field.
"""

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from scenes.errors import InputError
from scenes.library import DEFAULT_PART
from scenes.part import DEFAULT_DENSITY

RECIPE_VERSION = 1
RECIPES_DIR = Path(__file__).parent / "recipes"


@dataclass(frozen=True)
class PartCount:
    """``count`` instances of one part: a built-in name or a mesh path with its ``units``,
    made of material of ``density`` kg/m^3."""

    part: str = DEFAULT_PART
    count: int = 10
    units: str = "mm"
    density: float = DEFAULT_DENSITY


@dataclass(frozen=True)
class BinSpec:
    """An open box, floor centre at the world origin, z up.

    Attributes
    ----------
    inner_size : (3,) tuple of float
        Inside length (x), width (y) and wall height (z), metres.
    wall_thickness : float
        Metres.
    """

    inner_size: tuple = (0.30, 0.20, 0.15)
    wall_thickness: float = 0.01


@dataclass(frozen=True)
class PhysicsSettings:
    """How the pile is dropped and when it counts as settled.

    Attributes
    ----------
    timestep : float
        Seconds per physics step.
    solver_iterations : int
        Bullet's sequential-impulse iterations per step.
    friction, rolling_friction, spinning_friction, restitution : float
        Contact coefficients of parts and bin.
    cone_friction : bool
        Bullet's exact friction cone instead of its pyramid approximation; the cone
        leaves piles creeping longer (measured in ``benchmarks/settle.py``).
    contact_breaking_threshold : float
        Metres; Bullet keeps contact points this far apart. Its default (0.02 m) is most of
        a part's size here and keeps piles jittering.
    linear_damping, angular_damping : float
    settle_linear_speed : float
        m/s; settled when every part moves slower than this ...
    settle_angular_speed : float
        rad/s; ... and turns slower than this ...
    settle_hold_time : float
        ... for this many seconds in a row.
    max_sim_time : float
        Simulated seconds before an attempt is given up as not settled.
    max_penetration : float
        Metres; deepest allowed interpenetration after settling.
    max_attempts : int
        Re-drops with the next sub-seed before giving up.
    """

    timestep: float = 1.0 / 240.0
    solver_iterations: int = 50
    friction: float = 0.5
    rolling_friction: float = 0.0005
    spinning_friction: float = 0.001
    restitution: float = 0.0
    cone_friction: bool = False
    contact_breaking_threshold: float = 0.002
    linear_damping: float = 0.04
    angular_damping: float = 0.04
    settle_linear_speed: float = 0.005
    settle_angular_speed: float = 0.05
    settle_hold_time: float = 0.1
    max_sim_time: float = 10.0
    max_penetration: float = 0.001
    max_attempts: int = 5


@dataclass(frozen=True)
class SceneRecipe:
    """A scene: parts and counts, the bin, the seed and the physics settings."""

    parts: tuple = (PartCount(),)
    seed: int = 0
    bin: BinSpec = field(default_factory=BinSpec)
    physics: PhysicsSettings = field(default_factory=PhysicsSettings)

    def __post_init__(self):
        _check_recipe(self)

    @property
    def instance_count(self):
        return sum(pc.count for pc in self.parts)

    def to_dict(self):
        d = dataclasses.asdict(self)
        d["bin"]["inner_size"] = list(self.bin.inner_size)
        return {"version": RECIPE_VERSION, **d}

    def to_json(self):
        return json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, d, *, name="recipe"):
        if not isinstance(d, dict):
            raise InputError(f"{name}: expected a JSON object, got {type(d).__name__}")
        d = dict(d)
        version = d.pop("version", RECIPE_VERSION)
        if version != RECIPE_VERSION:
            raise InputError(f"{name}: version {version!r}; expected {RECIPE_VERSION}")
        _no_unknown_keys(d, cls, name)
        parts = d.get("parts", [dataclasses.asdict(PartCount())])
        if not isinstance(parts, list) or not parts:
            raise InputError(f"{name}.parts: expected a non-empty list of {{part, count, units}}")
        kwargs = {
            "parts": tuple(_build(PartCount, p, f"{name}.parts[{i}]") for i, p in enumerate(parts)),
            "seed": _typed(d.get("seed", 0), int, f"{name}.seed"),
            "bin": _build(BinSpec, d.get("bin", {}), f"{name}.bin"),
            "physics": _build(PhysicsSettings, d.get("physics", {}), f"{name}.physics"),
        }
        return cls(**kwargs)

    @classmethod
    def from_json(cls, text, *, name="recipe"):
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"{name}: not valid JSON ({exc.msg} at line {exc.lineno}); expected a recipe object") from exc
        return cls.from_dict(d, name=name)

    @classmethod
    def load(cls, path):
        """A recipe from a JSON file, or a built-in recipe by name (:func:`builtin_recipes`)."""
        spec = str(path)
        if spec in builtin_recipes():
            path = RECIPES_DIR / f"{spec}.json"
        path = Path(path)
        if not path.is_file():
            raise InputError(
                f"--recipe {spec}: not found; expected a recipe JSON file or one of {', '.join(builtin_recipes())}"
            )
        return cls.from_json(path.read_text(encoding="utf-8"), name=f"recipe {path}")


def builtin_recipes():
    """Names of the recipes shipped in ``scenes/recipes/``."""
    return tuple(sorted(p.stem for p in RECIPES_DIR.glob("*.json")))


def _no_unknown_keys(d, cls, name):
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise InputError(f"{name}: unknown key {unknown[0]!r}; expected keys among {', '.join(sorted(known))}")


def _typed(value, kind, name):
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"{name}: {value!r}; expected a finite number")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{name}: {value!r}; expected an integer")
        return value
    if kind is bool:
        if not isinstance(value, bool):
            raise InputError(f"{name}: {value!r}; expected true or false")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise InputError(f"{name}: {value!r}; expected a string")
        return value
    raise TypeError(kind)


def _build(cls, d, name):
    if not isinstance(d, dict):
        raise InputError(f"{name}: expected a JSON object, got {type(d).__name__}")
    _no_unknown_keys(d, cls, name)
    defaults = cls()
    kwargs = {}
    for f in dataclasses.fields(cls):
        value = d.get(f.name, getattr(defaults, f.name))
        default = getattr(defaults, f.name)
        if isinstance(default, tuple):
            if not isinstance(value, (list, tuple)) or len(value) != len(default):
                raise InputError(f"{name}.{f.name}: {value!r}; expected a list of {len(default)} numbers")
            kwargs[f.name] = tuple(_typed(v, float, f"{name}.{f.name}") for v in value)
        else:
            kwargs[f.name] = _typed(value, type(default), f"{name}.{f.name}")
    return cls(**kwargs)


def _check_recipe(r):
    seen = set()
    for i, pc in enumerate(r.parts):
        if not isinstance(pc, PartCount):
            raise InputError(f"recipe.parts[{i}]: expected a PartCount, got {type(pc).__name__}")
        if pc.part in seen:
            raise InputError(f"recipe.parts[{i}]: part {pc.part!r} is listed twice; expected each part once")
        seen.add(pc.part)
        if pc.count < 1:
            raise InputError(f"recipe.parts[{i}].count: {pc.count}; expected a positive integer")
        if pc.units not in ("mm", "m"):
            raise InputError(f"recipe.parts[{i}].units: {pc.units!r}; expected 'mm' or 'm'")
        if not 100.0 <= pc.density <= 25000.0:
            raise InputError(f"recipe.parts[{i}].density: {pc.density!r}; expected 100-25000 kg/m^3")
    if r.instance_count > 500:
        raise InputError(f"recipe: {r.instance_count} parts; expected at most 500")
    if any(not s > 0 for s in r.bin.inner_size) or not r.bin.wall_thickness > 0:
        raise InputError(f"recipe.bin: {r.bin}; expected positive sizes")
    ph = r.physics
    for name in ("timestep", "contact_breaking_threshold", "settle_linear_speed", "settle_angular_speed", "max_sim_time", "max_penetration"):
        if not getattr(ph, name) > 0:
            raise InputError(f"recipe.physics.{name}: {getattr(ph, name)!r}; expected a positive number")
    if ph.timestep > 0.02:
        raise InputError(f"recipe.physics.timestep: {ph.timestep!r}; expected at most 0.02 s")
    if ph.max_attempts < 1 or ph.solver_iterations < 1:
        raise InputError("recipe.physics: max_attempts and solver_iterations must be >= 1")
    if r.seed < 0:
        raise InputError(f"recipe.seed: {r.seed}; expected a non-negative integer")
