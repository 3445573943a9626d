"""Scene recipes: what a scene is made of, as frozen dataclasses that round-trip JSON.

``SceneRecipe.from_json(recipe.to_json()) == recipe`` holds exactly: floats are written
with ``repr`` and read back bit for bit. ``from_dict`` refuses unknown keys, wrong types
and out-of-range values with an :class:`~scenes.errors.InputError` naming the field.
"""

import dataclasses
import json
import math

import numpy as np
from dataclasses import dataclass, field
from pathlib import Path

from scenes.errors import InputError
from scenes.library import DEFAULT_PART
from scenes.part import DEFAULT_DENSITY

RECIPE_VERSION = 1
RECIPES_DIR = Path(__file__).parent / "recipes"


def _typed(value, kind, name):
    if isinstance(value, np.generic):
        value = value.item()
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{name}: {value!r}; expected a finite number")
        try:
            value = float(value)
        except OverflowError:
            raise InputError(f"{name}: an integer of {len(str(value))} digits; expected a finite number") from None
        if not math.isfinite(value):
            raise InputError(f"{name}: {value!r}; expected a finite number")
        return value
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


def _coerced(cls, values, name):
    """``values`` converted to the types of ``cls``'s defaults (numpy scalars, lists, ints
    for floats), refusing what does not convert, with the field named."""
    out = {}
    for f in dataclasses.fields(cls):
        value, default = values[f.name], f.default
        if isinstance(default, tuple):
            if isinstance(value, np.ndarray):
                value = value.tolist()
            if not isinstance(value, (list, tuple)) or len(value) != len(default):
                raise InputError(f"{name}.{f.name}: {value!r}; expected a list of {len(default)} numbers")
            out[f.name] = tuple(_typed(v, float, f"{name}.{f.name}") for v in value)
        else:
            out[f.name] = _typed(value, type(default), f"{name}.{f.name}")
    return out


def _coerce_fields(obj, name):
    """Coerce a frozen dataclass's own fields in place (from ``__post_init__``), so that what a
    caller built in Python writes JSON that reads back equal."""
    values = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    for key, value in _coerced(type(obj), values, name).items():
        object.__setattr__(obj, key, value)


@dataclass(frozen=True)
class PartCount:
    """``count`` instances of one part: a built-in name or a mesh path with its ``units``,
    made of material of ``density`` kg/m^3.

    ``material`` is how it renders: ``diffuse`` (Lambertian of reflectance ``albedo``, the
    paper's assumption) or ``roughconductor`` (aluminium with GGX roughness ``roughness``,
    for studies of metal parts; photometric stereo is not expected to work on it).
    """

    part: str = DEFAULT_PART
    count: int = 10
    units: str = "mm"
    density: float = DEFAULT_DENSITY
    albedo: float = 0.6
    material: str = "diffuse"
    roughness: float = 0.2

    def __post_init__(self):
        _coerce_fields(self, "recipe.part")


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

    def __post_init__(self):
        _coerce_fields(self, "recipe.bin")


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
        Contact coefficients given to every part and to the bin. Bullet multiplies the two
        bodies' coefficients of a contact, so friction 0.5 acts as a Coulomb coefficient of
        0.25 (aluminium on a plastic bin); 0.6 (0.36) heaped 60 holed blocks over the rim.
    cone_friction : bool
        Bullet's exact friction cone instead of its pyramid approximation; the cone
        leaves piles creeping longer (measured in ``benchmarks/settle.py``).
    contact_breaking_threshold : float
        Metres; Bullet keeps a contact point until its bodies are this far apart and starts
        one as close. Bullet's default; at 2 mm a single-hull part fell into the floor.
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
        Attempts in all (the first drop and its re-drops with the next sub-seeds).
    """

    timestep: float = 1.0 / 240.0
    solver_iterations: int = 50
    friction: float = 0.5
    rolling_friction: float = 0.0005
    spinning_friction: float = 0.001
    restitution: float = 0.0
    cone_friction: bool = False
    contact_breaking_threshold: float = 0.02
    linear_damping: float = 0.04
    angular_damping: float = 0.04
    settle_linear_speed: float = 0.005
    settle_angular_speed: float = 0.05
    settle_hold_time: float = 0.1
    max_sim_time: float = 10.0
    max_penetration: float = 0.001
    max_attempts: int = 5

    def __post_init__(self):
        _coerce_fields(self, "recipe.physics")


@dataclass(frozen=True)
class RigSpec:
    """The sensor: three light sources and a stereo pair of cameras over the bin.

    Attributes
    ----------
    light_zenith_deg : float
        Angle of every light source from the vertical (world z).
    light_azimuths_deg : (3,) tuple of float
        Azimuths from world +x towards +y, one per light source and image.
    light_kind : str
        ``directional`` (distant lights, the photometric-stereo assumption) or ``point``.
    light_irradiance : float
        W/m^2 on a surface square to the light (for ``point``: at the bin's floor centre).
        The default, pi, makes a white Lambertian face square to the light radiance 1.
    light_distance : float
        Metres from the bin's floor centre to a point light.
    camera_height : float
        Metres of both camera centres above the bin floor.
    baseline : float
        Metres between the camera centres, along world x; both look at the floor centre.
    fov_x_deg : float
        Horizontal field of view.
    bin_albedo, ground_albedo : float
        Lambertian reflectance of the bin and of the ground around it.
    """

    light_zenith_deg: float = 40.0
    light_azimuths_deg: tuple = (0.0, 120.0, 240.0)
    light_kind: str = "directional"
    light_irradiance: float = math.pi
    light_distance: float = 1.0
    camera_height: float = 0.85
    baseline: float = 0.10
    fov_x_deg: float = 24.0
    bin_albedo: float = 0.35
    ground_albedo: float = 0.5

    def __post_init__(self):
        _coerce_fields(self, "recipe.rig")


@dataclass(frozen=True)
class SceneRecipe:
    """A scene: parts and counts, the bin, the seed, the physics settings and the sensor rig."""

    parts: tuple = (PartCount(),)
    seed: int = 0
    bin: BinSpec = field(default_factory=BinSpec)
    physics: PhysicsSettings = field(default_factory=PhysicsSettings)
    rig: RigSpec = field(default_factory=RigSpec)

    def __post_init__(self):
        if isinstance(self.parts, PartCount):
            object.__setattr__(self, "parts", (self.parts,))
        if not isinstance(self.parts, (list, tuple)):
            raise InputError(f"recipe.parts: {self.parts!r}; expected a sequence of PartCount")
        object.__setattr__(self, "parts", tuple(self.parts))
        object.__setattr__(self, "seed", _typed(self.seed, int, "recipe.seed"))
        _check_recipe(self)

    @property
    def instance_count(self):
        return sum(pc.count for pc in self.parts)

    def to_dict(self):
        d = dataclasses.asdict(self)
        d["bin"]["inner_size"] = list(self.bin.inner_size)
        d["rig"]["light_azimuths_deg"] = list(self.rig.light_azimuths_deg)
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
            "rig": _build(RigSpec, d.get("rig", {}), f"{name}.rig"),
        }
        return cls(**kwargs)

    @classmethod
    def from_json(cls, text, *, name="recipe"):
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"{name}: not valid JSON ({exc.msg} at line {exc.lineno}); expected a recipe object") from exc
        except RecursionError as exc:
            raise InputError(f"{name}: nested too deeply to be a recipe; expected a recipe object") from exc
        except ValueError as exc:  # e.g. an integer longer than Python's 4300-digit limit
            raise InputError(f"{name}: {str(exc).splitlines()[0]}; expected a recipe object") from exc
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
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"--recipe {spec}: cannot be read as UTF-8 text ({exc}); expected a JSON file") from exc
        recipe = cls.from_json(text, name=f"recipe {path}")
        # mesh paths in a recipe are relative to the recipe's folder; keep them absolute
        from scenes.library import is_mesh_path

        parts = tuple(
            dataclasses.replace(pc, part=str((path.parent / pc.part).resolve()))
            if is_mesh_path(pc.part) and not Path(pc.part).is_absolute() else pc
            for pc in recipe.parts
        )
        return recipe.replace(parts=parts)


def builtin_recipes():
    """Names of the recipes shipped in ``scenes/recipes/``."""
    return tuple(sorted(p.stem for p in RECIPES_DIR.glob("*.json")))


def _no_unknown_keys(d, cls, name):
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise InputError(f"{name}: unknown key {unknown[0]!r}; expected keys among {', '.join(sorted(known))}")


def _build(cls, d, name):
    if not isinstance(d, dict):
        raise InputError(f"{name}: expected a JSON object, got {type(d).__name__}")
    _no_unknown_keys(d, cls, name)
    values = {f.name: d.get(f.name, f.default) for f in dataclasses.fields(cls)}
    return cls(**_coerced(cls, values, name))


PHYSICS_RANGES = {  # field: (lowest, highest, unit)
    "timestep": (1e-4, 0.02, "s"),
    "solver_iterations": (1, 1000, ""),
    "friction": (0.0, 5.0, ""),
    "rolling_friction": (0.0, 1.0, ""),
    "spinning_friction": (0.0, 1.0, ""),
    "restitution": (0.0, 1.0, ""),
    "contact_breaking_threshold": (1e-4, 0.1, "m"),
    "linear_damping": (0.0, 1.0, ""),
    "angular_damping": (0.0, 1.0, ""),
    "settle_linear_speed": (1e-5, 1.0, "m/s"),
    "settle_angular_speed": (1e-4, 10.0, "rad/s"),
    "settle_hold_time": (0.01, 10.0, "s"),
    "max_sim_time": (0.01, 120.0, "s"),
    "max_penetration": (1e-5, 0.05, "m"),
    "max_attempts": (1, 50, ""),
}
RIG_RANGES = {
    "light_zenith_deg": (0.0, 80.0, "deg"),
    "light_irradiance": (1e-3, 1e4, "W/m^2"),
    "light_distance": (0.1, 100.0, "m"),
    "camera_height": (0.1, 10.0, "m"),
    "baseline": (0.0, 2.0, "m"),
    "fov_x_deg": (1.0, 120.0, "deg"),
    "bin_albedo": (0.0, 1.0, ""),
    "ground_albedo": (0.0, 1.0, ""),
}
MIN_LIGHT_DET = 0.01  # |det| of the three light directions; the default rig has 0.82, zenith 5 deg 0.02
MATERIALS = ("diffuse", "roughconductor")
LIGHT_KINDS = ("directional", "point")
MAX_PARTS = 500
SEED_MAX = 2**63 - 1


def _in_range(value, lo, hi, name, unit=""):
    if not lo <= value <= hi:
        unit = f" {unit}" if unit else ""
        raise InputError(f"{name}: {value!r}; expected {lo:g} to {hi:g}{unit}")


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
        _in_range(pc.density, 100.0, 25000.0, f"recipe.parts[{i}].density", "kg/m^3")
        _in_range(pc.albedo, 0.0, 1.0, f"recipe.parts[{i}].albedo")
        if pc.material not in MATERIALS:
            raise InputError(f"recipe.parts[{i}].material: {pc.material!r}; expected one of {', '.join(MATERIALS)}")
        _in_range(pc.roughness, 0.001, 1.0, f"recipe.parts[{i}].roughness")
    if r.instance_count > MAX_PARTS:
        raise InputError(f"recipe (or --count): {r.instance_count} parts; expected at most {MAX_PARTS}")
    for k, size in enumerate(r.bin.inner_size):
        _in_range(size, 0.01, 2.0, f"recipe.bin.inner_size[{k}]", "m")
    _in_range(r.bin.wall_thickness, 0.001, 0.5, "recipe.bin.wall_thickness", "m")
    for name, (lo, hi, unit) in PHYSICS_RANGES.items():
        _in_range(getattr(r.physics, name), lo, hi, f"recipe.physics.{name}", unit)
    _in_range(r.seed, 0, SEED_MAX, "recipe.seed")
    for name, (lo, hi, unit) in RIG_RANGES.items():
        _in_range(getattr(r.rig, name), lo, hi, f"recipe.rig.{name}", unit)
    for k, azimuth in enumerate(r.rig.light_azimuths_deg):
        _in_range(azimuth, -360.0, 360.0, f"recipe.rig.light_azimuths_deg[{k}]", "deg")
    if r.rig.light_kind not in LIGHT_KINDS:
        raise InputError(f"recipe.rig.light_kind: {r.rig.light_kind!r}; expected one of {', '.join(LIGHT_KINDS)}")
    zen = math.radians(r.rig.light_zenith_deg)
    S = np.array([[math.sin(zen) * math.cos(math.radians(a)), math.sin(zen) * math.sin(math.radians(a)), math.cos(zen)]
                  for a in r.rig.light_azimuths_deg])
    if abs(np.linalg.det(S)) < MIN_LIGHT_DET:
        raise InputError(f"recipe.rig: zenith {r.rig.light_zenith_deg!r} deg and azimuths "
                         f"{list(r.rig.light_azimuths_deg)!r} give light directions that are nearly coplanar "
                         f"(det {np.linalg.det(S):.3g}); expected three independent directions for photometric stereo")
    if r.rig.camera_height <= r.bin.inner_size[2] + 0.05:
        raise InputError(f"recipe.rig.camera_height: {r.rig.camera_height!r} m; expected at least 5 cm above the "
                         f"bin's {r.bin.inner_size[2]!r} m walls")
