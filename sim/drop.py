"""Dropping parts into a bin until the pile settles, with exact ground truth.

Spawning. Parts arrive in waves: one part per cell of a grid one bounding-sphere
diameter wide over the bin, each at a random orientation and jittered inside its cell,
just above the rim, so no two start in contact. The next wave comes when the last has
fallen clear of the spawn level (or after 0.3 s, then above the pile if the bin is full).
Dropping everything at once from a tall column made parts arrive fast enough to bounce
out and set off avalanches that left long settling tails (``benchmarks/README.md``).
All random numbers come from
``numpy.random.default_rng([recipe.seed, attempt])``.

Settling. The pile is settled when every part moves slower than
``settle_linear_speed`` and turns slower than ``settle_angular_speed`` for
``settle_hold_time`` seconds: its pose changes by less than speed x hold time over the
window, and in no 20 ms check interval of it does it move faster than 4x those speeds.
Speeds come from pose changes, not from Bullet's instantaneous velocities: in a deep pile
those carry solver chatter of 0.05-0.15 rad/s on parts that go nowhere (measured on 60-part
piles), which kept settled piles "moving" for seconds.

Checks. After settling every part must lie inside the bin (its centre of mass over the
bin's inner footprint and above its floor; a full bin may heap above the rim) and no
contact may interpenetrate deeper than ``max_penetration``; a failed attempt is
re-dropped with the next sub-seed and the user is told through logging.
"""

import dataclasses
import logging
import time
from dataclasses import dataclass, field

import numpy as np

from scenes.errors import InputError
from scenes.library import load_part
from scenes.transforms import make_transform, random_rotation
from sim.physics import Physics

log = logging.getLogger(__name__)

MAX_FILL = 0.4  # parts' own volume over the bin's: a random pile heaps over the rim beyond (60 holed blocks: 0.28)
THIN_PART = 0.008  # m: parts thinner than this get Bullet substeps (2 mm plates tunnelled at 1/240 s)
SURGE_FACTOR = 4.0  # no part may move faster than this x the settle speeds in any 20 ms of the hold window
WAVE_LEVELS = 2  # grid levels spawned at once
WAVE_MAX_WAIT = 0.3  # s: the longest a wave waits for the last to fall clear of the spawn level
WAVE_CLEARANCE = 0.005  # m between the highest part's centre + one cell and a wave spawned above a full bin

PALETTE = (
    (0.85, 0.55, 0.25), (0.35, 0.6, 0.85), (0.45, 0.75, 0.4), (0.85, 0.4, 0.45), (0.7, 0.55, 0.85),
    (0.85, 0.8, 0.35),
)


@dataclass(frozen=True)
class Instance:
    """One dropped part: ``T_world_obj`` (4, 4) float64 maps its object frame to the world."""

    id: int
    part: str
    T_world_obj: np.ndarray

    def to_dict(self):
        return {"id": self.id, "part": self.part, "T_world_obj": np.asarray(self.T_world_obj).tolist()}


@dataclass(frozen=True)
class DropResult:
    """The settled pile and how it was reached.

    Attributes
    ----------
    recipe : scenes.recipe.SceneRecipe
    instances : tuple of Instance
    T_world_bin : (4, 4) float64
    settled, all_inside : bool
    max_penetration : float
        Metres.
    sim_time : float
        Simulated seconds of the accepted attempt.
    steps : int
    attempt : int
        Index of the accepted (or last) attempt; its sub-seed is ``[recipe.seed, attempt]``.
    spawned : int
        Parts that entered the world; fewer than the recipe's when ``max_sim_time`` ran out
        while parts were still arriving.
    substeps : int
        Bullet substeps per step, from the thinnest part (:func:`substeps_for`).
    failures : tuple of str
        Why each rejected attempt was rejected (all of them when ``ok`` is False).
    wall_time : float
        Seconds spent, all attempts; not part of the ground truth.
    """

    recipe: object
    instances: tuple
    T_world_bin: np.ndarray
    settled: bool
    all_inside: bool
    max_penetration: float
    sim_time: float
    steps: int
    attempt: int
    spawned: int = -1
    substeps: int = 1
    failures: tuple = ()
    wall_time: float = field(default=0.0, compare=False)

    @property
    def ok(self):
        return (self.settled and self.all_inside and self.spawned == self.recipe.instance_count
                and self.max_penetration <= self.recipe.physics.max_penetration)

    def ground_truth(self):
        """JSON-ready ground truth, identical bit for bit for the same recipe."""
        return {
            "T_world_bin": np.asarray(self.T_world_bin).tolist(),
            "instances": [i.to_dict() for i in self.instances],
            "checks": {
                "ok": self.ok, "settled": self.settled, "all_inside": self.all_inside,
                "max_penetration_m": self.max_penetration, "sim_time_s": self.sim_time, "steps": self.steps,
                "attempt": self.attempt, "sub_seed": [self.recipe.seed, self.attempt], "spawned": self.spawned,
                "substeps": self.substeps,
                "failures": list(self.failures),
            },
        }


def drop(recipe, *, parts=None):
    """Drop the recipe's parts into its bin and let them settle.

    Parameters
    ----------
    recipe : scenes.recipe.SceneRecipe
    parts : dict of str to scenes.part.Part, optional
        Parts by recipe name; loaded with :func:`scenes.library.load_part` when missing.

    Returns
    -------
    DropResult
        ``ok`` is False only if every one of ``max_attempts`` attempts failed; it then
        holds the last attempt.

    Raises
    ------
    InputError
        When the parts' volume exceeds 40% of the bin's: such a pile cannot settle inside.
    """
    parts = dict(parts or {})
    for pc in recipe.parts:
        if pc.part not in parts:
            parts[pc.part] = load_part(pc.part, units=pc.units, density=pc.density)
    check_capacity(recipe, parts)
    t0 = time.perf_counter()
    failures = []
    for attempt in range(recipe.physics.max_attempts):
        result = _attempt(recipe, parts, attempt)
        if result.ok:
            break
        reason = _failure_reason(result)
        failures.append(f"attempt {attempt}: {reason}")
        if attempt + 1 < recipe.physics.max_attempts:
            log.warning("drop of seed %d attempt %d failed (%s); re-dropping with sub-seed [%d, %d]",
                        recipe.seed, attempt, reason, recipe.seed, attempt + 1)
        else:
            log.warning("drop of seed %d failed all %d attempts; keeping the last", recipe.seed, attempt + 1)
    return dataclasses.replace(result, failures=tuple(failures), wall_time=time.perf_counter() - t0)


def substeps_for(parts):
    """Bullet substeps per step so that the thinnest part cannot tunnel through another:
    one per ``THIN_PART`` metres of thinness missing (a 2 mm plate: 4; the built-ins: 1)."""
    thinnest = min(float(np.min(p.mesh.bounding_box_oriented.primitive.extents)) for p in parts)
    return max(1, int(np.ceil(THIN_PART / thinnest - 1e-9)))


def check_capacity(recipe, parts):
    """Refuse a recipe whose parts cannot fit in its bin (:class:`InputError`)."""
    lx, ly, h = recipe.bin.inner_size
    volume = sum(parts[pc.part].volume * pc.count for pc in recipe.parts)
    if volume > MAX_FILL * lx * ly * h:
        raise InputError(
            f"--count/recipe: {recipe.instance_count} parts of {volume * 1e3:.2f} L do not fit a "
            f"{lx * ly * h * 1e3:.1f} L bin; expected parts of at most {MAX_FILL:.0%} of its volume"
        )


def _failure_reason(r):
    reasons = []
    if r.spawned < r.recipe.instance_count:
        reasons.append(f"only {r.spawned} of {r.recipe.instance_count} parts arrived in {r.sim_time:.1f} s")
    if not r.settled:
        reasons.append(f"not settled after {r.sim_time:.1f} s")
    if not r.all_inside:
        reasons.append("a part left the bin")
    if r.max_penetration > r.recipe.physics.max_penetration:
        reasons.append(f"interpenetration {r.max_penetration * 1e3:.2f} mm")
    return ", ".join(reasons)



def pose_speeds(T_before, T_after, dt):
    """Linear and angular speed of bodies from two pose snapshots.

    Parameters
    ----------
    T_before, T_after : (N, 4, 4) float64, poses ``dt`` seconds apart.
    dt : float, seconds.

    Returns
    -------
    linear : (N,) float64, m/s, of the origin of each frame.
    angular : (N,) float64, rad/s.
    """
    linear = np.linalg.norm(T_after[:, :3, 3] - T_before[:, :3, 3], axis=1) / dt
    R_rel = np.einsum("nij,nkj->nik", T_after[:, :3, :3], T_before[:, :3, :3])
    cos = np.clip((np.trace(R_rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return linear, np.arccos(cos) / dt


def _colors(recipe):
    return {pc.part: PALETTE[i % len(PALETTE)] + (1.0,) for i, pc in enumerate(recipe.parts)}


def spawn_grid(recipe, r_max):
    """The spawn cells of one wave: centres ``(K, 2)`` in the bin's xy, and the cell size."""
    lx, ly, _ = recipe.bin.inner_size
    cell = 2.0 * r_max * 1.02
    nx, ny = max(1, int(lx // cell)), max(1, int(ly // cell))
    xs = (np.arange(nx) + 0.5) * (lx / nx) - lx / 2
    ys = (np.arange(ny) + 0.5) * (ly / ny) - ly / 2
    return np.array([(x, y) for y in ys for x in xs]), cell


def spawn_wave(recipe, radii, z, rng, *, r_max=None, levels=1):
    """Start poses of one wave of parts: one per grid cell, level by level from height ``z``.

    Parameters
    ----------
    recipe : SceneRecipe
    radii : (K,) array_like
        Bounding radius of each part of the wave, metres; K <= levels x number of cells.
    z : float
        Height of the centres of the lowest level, metres; each level is one cell higher.
    rng : numpy.random.Generator
    r_max : float, optional
        Bounding radius the grid is sized for (default: the largest of ``radii``).
    levels : int

    Returns
    -------
    T_world_obj : (K, 4, 4) float64
    """
    lx, ly, _ = recipe.bin.inner_size
    radii = np.asarray(radii, dtype=np.float64)
    cells, cell = spawn_grid(recipe, float(radii.max()) if r_max is None else r_max)
    if len(radii) > levels * len(cells):
        raise ValueError(f"a wave holds at most {levels * len(cells)} parts, got {len(radii)}")
    half = np.array([lx / 2, ly / 2])
    poses = np.empty((len(radii), 4, 4))
    for i, r in enumerate(radii):
        level, slot = divmod(i, len(cells))
        room = np.maximum(0.0, np.minimum(half - np.abs(cells[slot]) - r, cell / 2 - r))
        xy = cells[slot] + (rng.random(2) * 2 - 1) * room
        poses[i] = make_transform(random_rotation(rng), (xy[0], xy[1], z + level * cell))
    return poses


def _attempt(recipe, parts, attempt, trace=None):
    """One drop with sub-seed ``[recipe.seed, attempt]``; ``trace`` (a list) collects
    ``(step, parts still moving)`` at every check, for diagnostics."""
    rng = np.random.default_rng([recipe.seed, attempt])
    names = [pc.part for pc in recipe.parts for _ in range(pc.count)]
    order = rng.permutation(len(names))
    names = [names[i] for i in order]
    ph = recipe.physics
    colors = _colors(recipe)
    substeps = substeps_for(parts[n] for n in set(names))
    with Physics(ph, substeps=substeps) as physics:
        T_world_bin = physics.add_bin(recipe.bin)
        radii = np.array([parts[n].radius for n in names])
        cells, cell = spawn_grid(recipe, float(radii.max()))
        h = recipe.bin.inner_size[2]
        check_every = max(1, int(round(0.02 / ph.timestep)))
        interval = check_every * ph.timestep
        n_hold = max(1, int(np.ceil(ph.settle_hold_time / interval - 1e-9)))  # check intervals per hold window
        max_steps = int(np.ceil(ph.max_sim_time / ph.timestep))
        max_wait = int(np.ceil(WAVE_MAX_WAIT / ph.timestep))
        bodies, steps, settled = [], 0, False
        waited = 0
        while steps < max_steps:
            if len(bodies) < len(names):
                heights = physics.poses(bodies)[:, 2, 3] if bodies else np.zeros(1)
                z_spawn = h + cell / 2
                if heights.max() < z_spawn - cell or waited >= max_wait:  # the last wave fell clear
                    z_spawn = max(z_spawn, heights.max() + cell + WAVE_CLEARANCE)
                    wave = names[len(bodies): len(bodies) + WAVE_LEVELS * len(cells)]
                    poses = spawn_wave(recipe, radii[len(bodies): len(bodies) + len(wave)], z_spawn, rng,
                                       r_max=float(radii.max()), levels=WAVE_LEVELS)
                    bodies += [physics.add_part(parts[n], T, color=colors[n]) for n, T in zip(wave, poses)]
                    waited = 0
                physics.step(check_every)
                steps += check_every
                waited += check_every
                history = [physics.poses(bodies)]
                continue
            physics.step(check_every)
            steps += check_every
            history.append(physics.poses(bodies))
            lin, ang = pose_speeds(history[-2], history[-1], interval)
            if np.any(lin >= SURGE_FACTOR * ph.settle_linear_speed) or np.any(ang >= SURGE_FACTOR * ph.settle_angular_speed):
                history = history[-1:]  # a surge: the hold window starts again
            elif len(history) > n_hold:
                history = history[-n_hold - 1:]
                lin, ang = pose_speeds(history[0], history[-1], n_hold * interval)
                if np.all(lin < ph.settle_linear_speed) and np.all(ang < ph.settle_angular_speed):
                    settled = True
                    break
            if trace is not None:
                trace.append((steps, int(np.sum((lin >= ph.settle_linear_speed) | (ang >= ph.settle_angular_speed)))))
        instances = tuple(Instance(i, n, T) for i, (n, T) in enumerate(zip(names, physics.poses(bodies))))
        penetration = physics.max_penetration()
    lx, ly, h = recipe.bin.inner_size
    inside = all(
        abs(inst.T_world_obj[0, 3]) < lx / 2 and abs(inst.T_world_obj[1, 3]) < ly / 2 and inst.T_world_obj[2, 3] > 0.0
        for inst in instances
    )
    return DropResult(
        recipe=recipe, instances=instances, T_world_bin=T_world_bin, settled=settled, all_inside=inside,
        max_penetration=penetration, sim_time=steps * ph.timestep, steps=steps, attempt=attempt,
        spawned=len(bodies), substeps=substeps,
    )


def rebuild(result, parts):
    """A fresh :class:`~sim.physics.Physics` world holding the bin and the parts of a
    settled pile at their poses (rebuilding from a pose snapshot is deterministic,
    pybullet's ``restoreState`` is not). The caller closes it.

    Parameters
    ----------
    result : DropResult
    parts : dict of str to scenes.part.Part

    Returns
    -------
    physics : sim.physics.Physics
    bodies : list of int, body id per instance
    """
    return build_world(result.recipe, result.instances, parts)


def build_world(recipe, instances, parts, *, substeps=None, physics=None):
    """:func:`rebuild` from the recipe and any pose snapshot (``instances``: sequence of
    :class:`Instance`), with ``substeps`` Bullet substeps per step (None: 1, or the client's).
    With ``physics`` (a :class:`sim.physics.Physics` of the recipe's settings), that client is
    emptied (:meth:`~sim.physics.Physics.reset`) and used: the world is the same as a new
    client's."""
    colors = _colors(recipe)
    if physics is None:
        physics = Physics(recipe.physics, substeps=1 if substeps is None else substeps)
    elif physics.settings != recipe.physics:
        raise ValueError(f"build_world: the physics client has settings {physics.settings}; "
                         f"expected the recipe's {recipe.physics}")
    else:
        physics.reset(substeps=substeps)
    physics.add_bin(recipe.bin)
    bodies = [physics.add_part(parts[i.part], i.T_world_obj, color=colors[i.part]) for i in instances]
    return physics, bodies
