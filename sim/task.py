"""The env's Task: how an episode starts, what the agent observes, the reward and the end.

A new task (another part mix, another gripper, another reward) is a new :class:`PickTask`
(or a subclass), not a new env: ``sim.env.BinPickEnv`` composes a task with the pile's
physics (``sim.pile``).

Observation modes (:data:`OBS_MODES`):

- ``images``: the sensor's six linear images, float32 ``(2, 3, H, W)`` W/(m^2 sr), re-rendered
  after every pick at the task's quality, with the calibration as arrays: ``K`` (2, 3, 3),
  ``T_world_cam`` (2, 4, 4) (OpenCV camera frames), ``light_directions`` (3, 3) (world, unit,
  towards each light) and ``irradiance`` (3,) W/m^2.
- ``maps``: the vision maps of those images (``vision.maps``, camera 0): ``needle`` (H, W, 3)
  float32 unit normals in the camera frame (0 where not solved), ``solved`` (H, W) int8 (the
  binary map), ``labels`` (H, W) int32 (its regions; 0 none), ``edges`` (H, W) int8, ``depth``
  (H, W) float32 metres along the camera's z (0 where unknown), and camera 0's ``K`` and
  ``T_world_cam``.
- ``state``: the ground truth (privileged): ``poses`` (N, 4, 4) float64 ``T_world_obj`` of each
  of the drop's N parts (zeros once picked), ``present`` (N,) int8, ``kind`` (N,) int64 (index
  into the recipe's parts).
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError
from sim.rig import quality as quality_preset

OBS_MODES = ("images", "maps", "state")
REWARDS = ("sparse", "shaped")
MAX_LABELS = 2 ** 16
WORLD_BOUND = 10.0  # m: poses, camera positions and depths lie within this of the bin (its ground is 2 m across)
BIG = float(np.finfo(np.float32).max)  # radiance, irradiance and focal lengths have no natural cap: finite, unbounded


@dataclass(frozen=True)
class EpisodeState:
    """Where an episode stands.

    Attributes
    ----------
    snapshot : sim.pile.Snapshot
    seed : int
        The drop's seed; images of pick k are rendered with seeds derived from it and k.
    parts : tuple of str
        The part of each of the drop's instances, by drop id.
    picks, successes, failures_in_row : int
    """

    snapshot: object
    seed: int
    parts: tuple
    picks: int = 0
    successes: int = 0
    failures_in_row: int = 0


class PickTask:
    """Clear a bin one pick at a time.

    Parameters
    ----------
    recipe : scenes.recipe.SceneRecipe
        The parts, the bin and the rig; its seed is replaced by each episode's.
    obs_mode : str
        One of :data:`OBS_MODES`.
    quality : str or sim.rig.Quality
        The renderer's preset for ``images`` and ``maps``.
    pick_budget : int, optional
        Picks before the episode is truncated (default twice the part count).
    max_failures : int
        Consecutive failed picks before it is truncated.
    reward : str
        ``sparse``: 1 for a successful pick, else 0. ``shaped``: also 0.2 x the fraction of the
        success lift a failed pick's target rose, and -0.1 for a tool that hit the bin.
    success_lift : float
        Metres a target must rise for success (the gripper's, ``scenes.grasps.Gripper``).
    """

    def __init__(self, recipe, *, obs_mode="images", quality="preview", pick_budget=None, max_failures=5,
                 reward="sparse", success_lift=0.10):
        if obs_mode not in OBS_MODES:
            raise InputError(f"obs_mode {obs_mode!r}; expected one of {', '.join(OBS_MODES)}")
        if reward not in REWARDS:
            raise InputError(f"reward {reward!r}; expected one of {', '.join(REWARDS)}")
        self.recipe = recipe
        self.obs_mode = obs_mode
        self.quality = quality_preset(quality)
        self.count = recipe.instance_count
        self.pick_budget = 2 * self.count if pick_budget is None else _positive(pick_budget, "pick_budget")
        self.max_failures = _positive(max_failures, "max_failures")
        self.reward_mode = reward
        self.success_lift = float(success_lift)
        if obs_mode != "state" and recipe.rig.light_kind != "directional":
            raise InputError(f"recipe.rig.light_kind {recipe.rig.light_kind!r} with obs_mode {obs_mode!r}; the images "
                             "observation carries directional lights (what photometric stereo takes): expected "
                             "'directional', or obs_mode 'state'")
        self.kinds = tuple(pc.part for pc in recipe.parts)

    # -- spaces -----------------------------------------------------------------------
    def observation_space(self):
        from gymnasium import spaces

        n, w_ = self.count, WORLD_BOUND
        if self.obs_mode == "state":
            return spaces.Dict({
                "poses": spaces.Box(-w_, w_, (n, 4, 4), np.float64),
                "present": spaces.MultiBinary(n),
                "kind": spaces.MultiDiscrete(np.full(n, len(self.kinds), dtype=np.int64)),
            })
        h, w = self.quality.height, self.quality.width
        if self.obs_mode == "images":
            return spaces.Dict({
                "images": spaces.Box(0.0, BIG, (2, 3, h, w), np.float32),
                "K": spaces.Box(0.0, BIG, (2, 3, 3), np.float64),
                "T_world_cam": spaces.Box(-w_, w_, (2, 4, 4), np.float64),
                "light_directions": spaces.Box(-1.0, 1.0, (3, 3), np.float64),
                "irradiance": spaces.Box(0.0, BIG, (3,), np.float64),
            })
        return spaces.Dict({
            "needle": spaces.Box(-1.0, 1.0, (h, w, 3), np.float32),
            "solved": spaces.MultiBinary((h, w)),
            "labels": spaces.Box(0, MAX_LABELS, (h, w), np.int32),
            "edges": spaces.MultiBinary((h, w)),
            "depth": spaces.Box(0.0, w_, (h, w), np.float32),
            "K": spaces.Box(0.0, BIG, (3, 3), np.float64),
            "T_world_cam": spaces.Box(-w_, w_, (4, 4), np.float64),
        })

    # -- episode ----------------------------------------------------------------------
    def observation(self, physics, state):
        """The observation of ``state`` (fresh arrays: nothing aliases the task's own)."""
        if self.obs_mode == "state":
            return self.ground_truth(state)
        scene = self.render(physics, state)
        if self.obs_mode == "images":
            return images_observation(scene)
        return maps_observation(scene)

    def render(self, physics, state):
        """The sensor's ``sim.scene_folder.Scene`` of the pile as it is now."""
        from sim.scene_folder import render_instances

        recipe = self.recipe.replace(seed=image_seed(state.seed, state.picks))
        return render_instances(recipe, state.snapshot.instances, self.quality, parts=physics.parts)

    def ground_truth(self, state):
        n = self.count
        poses = np.zeros((n, 4, 4))
        present = np.zeros(n, dtype=np.int8)
        kind = np.zeros(n, dtype=np.int64)
        for inst, i in zip(state.snapshot.instances, state.snapshot.ids):
            poses[i] = inst.T_world_obj
            present[i] = 1
        for i, name in enumerate(state.parts):
            kind[i] = self.kinds.index(name)
        return {"poses": poses, "present": present, "kind": kind}

    def start(self, physics, seed):
        """``EpisodeState`` of a freshly dropped bin."""
        snapshot, result = physics.drop(seed)
        return EpisodeState(snapshot, int(seed), tuple(i.part for i in result.instances))

    def place(self, poses, seed):
        """``EpisodeState`` of the recipe's parts (in order) at ``poses`` ((N, 4, 4) float
        ``T_world_obj``; an all-zero matrix for a part already picked, as ``info["state"]``
        has them), not dropped; ``seed`` seeds the images."""
        from sim.drop import Instance
        from sim.pile import Snapshot

        T = np.array(poses, dtype=np.float64, copy=True)
        if T.shape != (self.count, 4, 4) or not np.all(np.isfinite(T)):
            raise InputError(f"reset options poses: shape {T.shape}; expected finite ({self.count}, 4, 4) "
                             "T_world_obj, one per part of the recipe")
        present = np.any(T != 0, axis=(1, 2))
        for i in np.nonzero(present)[0]:
            R = T[i, :3, :3]
            if (not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0
                    or not np.allclose(T[i, 3], [0, 0, 0, 1])):
                raise InputError(f"reset options poses[{i}]: not a rigid transform; expected a rotation (det +1) and "
                                 "translation with the last row 0 0 0 1 (or all zeros for a part already picked)")
        names = [pc.part for pc in self.recipe.parts for _ in range(pc.count)]
        ids = [int(i) for i in np.nonzero(present)[0]]
        instances = tuple(Instance(n, names[i], T[i]) for n, i in enumerate(ids))
        return EpisodeState(Snapshot(instances, tuple(ids)), int(seed), tuple(names))

    def reward(self, outcome):
        if outcome.success:
            return 1.0
        if self.reward_mode == "sparse":
            return 0.0
        if outcome.reason == "collision":
            return -0.1
        return 0.2 * min(1.0, max(0.0, outcome.rise) / self.success_lift)

    def advance(self, state, outcome, after):
        """The ``EpisodeState`` after a pick."""
        return EpisodeState(after, state.seed, state.parts, state.picks + 1, state.successes + int(outcome.success),
                            0 if outcome.success else state.failures_in_row + 1)

    def terminated(self, state):
        """No part is left in the bin."""
        return len(state.snapshot) == 0

    def truncated(self, state):
        """The pick budget is spent, or too many picks failed in a row."""
        return state.picks >= self.pick_budget or state.failures_in_row >= self.max_failures


def image_seed(seed, picks):
    """The render seed of the images seen before pick ``picks`` of the episode dropped with ``seed``."""
    return int((int(seed) * 1_000_003 + int(picks)) % (2 ** 31))


def images_observation(scene):
    """The ``images`` observation of a ``sim.scene_folder.Scene``."""
    return {
        "images": np.array(scene.images, dtype=np.float32),
        "K": np.stack([c.K for c in scene.cameras]).astype(np.float64),
        "T_world_cam": np.stack([c.T_world_cam for c in scene.cameras]).astype(np.float64),
        "light_directions": np.stack([l.direction for l in scene.lights]).astype(np.float64),
        "irradiance": np.array([l.irradiance for l in scene.lights], dtype=np.float64),
    }


def maps_observation(scene):
    """The ``maps`` observation of a ``sim.scene_folder.Scene`` (its maps from its images only)."""
    from vision.maps import compute_maps  # noqa: the task observes through the vision stack in this mode

    maps = compute_maps(scene.images, scene.cameras, scene.lights, scene.recipe.bin)
    needle = maps.needles[0]
    depth = np.nan_to_num(maps.depth, nan=0.0).astype(np.float32)
    return {
        "needle": np.clip(np.nan_to_num(needle.normals, nan=0.0), -1.0, 1.0).astype(np.float32),
        "solved": needle.solved.astype(np.int8),
        "labels": np.clip(maps.labels, 0, MAX_LABELS).astype(np.int32),
        "edges": maps.edges.edges.astype(np.int8),
        "depth": np.maximum(depth, 0.0),
        "K": np.array(scene.cameras[0].K, dtype=np.float64),
        "T_world_cam": np.array(scene.cameras[0].T_world_cam, dtype=np.float64),
    }


def observation_from_images(observation, recipe):
    """``(cameras, lights)`` (sim.rig) of an ``images`` observation: what a policy needs to
    run the vision stack on it."""
    from sim.rig import Camera, Light

    K, T = observation["K"], observation["T_world_cam"]
    h, w = observation["images"].shape[-2:]
    cameras = tuple(Camera(f"camera{c}", int(w), int(h), np.array(K[c]), np.array(T[c])) for c in range(len(K)))
    lights = tuple(Light(f"light{l}", "directional", np.array(d), float(e))
                   for l, (d, e) in enumerate(zip(observation["light_directions"], observation["irradiance"])))
    return cameras, lights


def _positive(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(f"{name} {value!r}; expected a positive integer")
    return int(value)

