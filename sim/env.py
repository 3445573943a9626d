"""``binpick/BinPick-v0``: a Gymnasium env in which each step is one pick attempt from a bin."""

import gymnasium as gym
import numpy as np

from scenes.errors import InputError
from scenes.grasps import DEFAULT_GRIPPER
from scenes.library import load_part
from scenes.recipe import PartCount, SceneRecipe
from sim.actions import ActionCoding
from sim.pile import PilePhysics
from sim.task import PickTask


class BinPickEnv(gym.Env):
    """Clear a physics-dropped bin of CAD parts, one simulated pick per step.

    Composed of a Physics (``sim.pile.PilePhysics``: the pybullet world, rebuilt from a pose
    snapshot for every pick, so episodes replay) and a Task (``sim.task.PickTask``: the
    episode's start, observation, reward and end). Each ``reset`` drops a fresh bin (the
    recipe's parts, seeded from the env's ``np_random``); each ``step`` simulates one pick
    (``sim.picking``: approach, suction seal or finger closing, lift by 15 cm, hold 1 s) and
    lets the pile settle again.

    ## Action space

    ``Box(-1, 1, (5,), float32)`` for ``gripper="suction"``, ``(7,)`` for ``"parallel_jaw"``;
    ``sim.actions.ActionCoding`` maps it to world units (``env.unwrapped.coding``):

    | index | suction / jaw                  | min          | max                  |
    |-------|--------------------------------|--------------|----------------------|
    | 0     | x of the point (world, m)      | -lx / 2      | lx / 2               |
    | 1     | y of the point (world, m)      | -ly / 2      | ly / 2               |
    | 2     | z of the point (world, m)      | 0            | bin height + 0.05    |
    | 3     | tilt of the approach from down | 0 deg        | 45 deg               |
    | 4     | azimuth of the tilt            | -180 deg     | 180 deg              |
    | 5     | jaw: yaw of the closing axis   | -90 deg      | 90 deg               |
    | 6     | jaw: opening width (m)         | 0            | 0.085                |

    The point is the suction cup's contact point or the jaws' grasp centre; the tool travels
    along the approach from 0.3 m before it and stops where it first meets a part or the
    floor. An action with a NaN, or a value outside ``[-1, 1]``, raises
    ``scenes.errors.InputError``.

    ## Observation space

    A ``Dict`` per ``obs_mode`` (tables in ``sim.task``): ``images`` (the six linear images
    and the calibration), ``maps`` (needle, binary, region, edge and depth maps of camera 0),
    ``state`` (ground-truth poses; privileged). ``images`` and ``maps`` are rendered again
    after every pick at ``quality`` (default ``preview``, 160 x 120).

    ## Rewards

    ``sparse`` (default): 1 for a successful pick (the target rose 10 cm and stayed held for
    1 s, and no other part rose 5 cm), 0 otherwise. ``shaped``: see ``sim.task.PickTask``.

    ## Episode end

    Terminated when no part is left in the bin. Truncated after ``pick_budget`` picks (default twice
    the part count) or ``max_failures`` failed picks in a row (default 5).

    ## Info

    ``reason`` (``picked``, ``collision``, ``nothing_there``, ``no_seal``, ``slipped``,
    ``lifted_two``; ``reset`` at reset), ``picked`` (the drop id of the picked part, -1 for
    none), ``target`` (the drop id of the part the tool held or landed on, -1), ``target_pose``
    (its ``T_world_obj`` before the pick, (4, 4), zeros for none), ``lifted`` (drop ids of other
    parts that rose), ``escaped`` (drop ids of parts the pick knocked out of the bin: they leave
    the episode, out of every action's reach), ``cycle_time`` (simulated seconds of the pick),
    ``rise`` (metres), ``remaining`` (parts in the bin), ``seed`` (the drop's), and ``state``
    (the ``state`` observation, for the ground-truth oracle).

    ## Arguments

    ``part`` (a built-in name or a mesh path, default ``holed_block``) and ``count`` (20), or a
    whole ``recipe`` (``scenes.recipe.SceneRecipe``, a dict or a JSON path); ``gripper``;
    ``obs_mode``; ``quality``; ``pick_budget``; ``max_failures``; ``reward``;
    ``render_mode`` (``rgb_array``: pybullet's top and oblique views of the pile).
    ``reset(options={"recipe": ...})`` drops another recipe with the same part count;
    ``reset(options={"poses": T})`` places the parts at ``T`` ((N, 4, 4) ``T_world_obj``, the
    recipe's parts in order; all zeros for a part already picked, as ``info["state"]["poses"]``
    has them) instead of dropping them: a replay from a pose snapshot, or a test's known pile.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(self, part="holed_block", count=20, *, recipe=None, gripper="suction", obs_mode="images",
                 quality="preview", pick_budget=None, max_failures=5, reward="sparse", render_mode=None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(f"render_mode {render_mode!r}; expected None or one of "
                             f"{', '.join(self.metadata['render_modes'])}")
        recipe = _recipe(recipe, part, count)
        self.coding = ActionCoding(gripper, tuple(recipe.bin.inner_size))
        self.task = PickTask(recipe, obs_mode=obs_mode, quality=quality, pick_budget=pick_budget,
                             max_failures=max_failures, reward=reward, success_lift=DEFAULT_GRIPPER.success_lift)
        self._parts = {pc.part: load_part(pc.part, units=pc.units, density=pc.density) for pc in recipe.parts}
        self.physics = PilePhysics(recipe, self._parts, DEFAULT_GRIPPER)
        self.render_mode = render_mode
        self.action_space = self.coding.space()
        self.observation_space = self.task.observation_space()
        self._state = None
        self._closed = False

    @property
    def recipe(self):
        return self.task.recipe

    @property
    def parts(self):
        """``{name: scenes.part.Part}`` of the recipe's parts."""
        return dict(self._parts)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"recipe", "poses"})
        if unknown:
            raise InputError(f"reset options {unknown}; expected 'recipe' and/or 'poses'")
        if "recipe" in options:
            self._use_recipe(_recipe(options["recipe"], None, None))
        drop_seed = int(self.np_random.integers(0, 2 ** 31 - 1))
        if "poses" in options:
            self._state = self.task.place(options["poses"], drop_seed)
        else:
            self._state = self.task.start(self.physics, drop_seed)
        info = self._info(self._state, None, None)
        return self.task.observation(self.physics, self._state), info

    def step(self, action):
        if self._state is None:
            raise InputError("step() before reset(): call reset() first")
        pick = self.coding.decode(action)
        before = self._state.snapshot
        outcome, after, escaped = self.physics.pick(before, pick)
        state = self.task.advance(self._state, outcome, after)
        self._state = state
        info = self._info(state, outcome, before)
        info["escaped"] = escaped
        obs = self.task.observation(self.physics, state)
        return obs, self.task.reward(outcome), self.task.terminated(state), self.task.truncated(state), info

    def render(self):
        if self.render_mode != "rgb_array" or self._state is None:
            return None
        return self.physics.view(self._state.snapshot)

    def close(self):
        self._state = None
        self.physics.close()
        self._closed = True

    # -- helpers --------------------------------------------------------------------
    def _use_recipe(self, recipe):
        if recipe.instance_count != self.task.count:
            raise InputError(f"reset options recipe: {recipe.instance_count} parts; this env's observation "
                             f"space holds {self.task.count} (make another env for another count)")
        if tuple(pc.part for pc in recipe.parts) != self.task.kinds:
            raise InputError(f"reset options recipe: parts {[pc.part for pc in recipe.parts]}; this env's observation "
                             f"space numbers {list(self.task.kinds)} (make another env for other parts)")
        if tuple(recipe.bin.inner_size) != tuple(self.recipe.bin.inner_size):
            raise InputError(f"reset options recipe: bin {list(recipe.bin.inner_size)}; this env's action space "
                             f"covers {list(self.recipe.bin.inner_size)}")
        t = self.task
        self.task = PickTask(recipe, obs_mode=t.obs_mode, quality=t.quality, pick_budget=t.pick_budget,
                             max_failures=t.max_failures, reward=t.reward_mode, success_lift=t.success_lift)
        self._parts = {pc.part: load_part(pc.part, units=pc.units, density=pc.density) for pc in recipe.parts}
        self.physics.close()
        self.physics = PilePhysics(recipe, self._parts, self.physics.gripper)
        self.observation_space = self.task.observation_space()

    def _info(self, state, outcome, before):
        ids = state.snapshot.ids
        info = {"reason": "reset", "picked": -1, "target": -1, "target_pose": np.zeros((4, 4)),
                "lifted": (), "escaped": (), "cycle_time": 0.0, "rise": 0.0, "remaining": len(ids), "seed": state.seed,
                "state": self.task.ground_truth(state)}
        if outcome is not None:
            target = before.ids[outcome.target] if outcome.target >= 0 else -1
            info.update(reason=outcome.reason, picked=target if outcome.success else -1, target=target,
                        lifted=tuple(before.ids[i] for i in outcome.lifted), cycle_time=outcome.cycle_time,
                        rise=outcome.rise)
            if outcome.target >= 0:
                info["target_pose"] = np.array(before.instances[outcome.target].T_world_obj)
        return info


def _recipe(recipe, part, count):
    if recipe is None:
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
            raise InputError(f"count {count!r}; expected a positive integer")
        return SceneRecipe(parts=(PartCount(part, int(count)),))
    if isinstance(recipe, SceneRecipe):
        return recipe
    if isinstance(recipe, dict):
        return SceneRecipe.from_dict(recipe)
    return SceneRecipe.load(recipe)
