"""The floor and the ceiling of picking: a random policy and a ground-truth oracle.

A policy is called as ``policy(observation, info) -> action`` (a normalised action of the
env's space) and has ``reset(seed=None)``. The vision policy, which sees only the images, is
``vision.policy.VisionPolicy``.
"""

import copy

import numpy as np

from scenes.errors import InputError
from scenes.grasps import JAW_MAX_OPENING, Pick, plan, top_height
from sim.actions import HEAP_MARGIN
from sim.drop import Instance
from sim.pile import Snapshot, WorldRays


class RandomPolicy:
    """Uniform actions over the whole action space (seeded; its own copy of the space, so the
    env's is left alone): the floor. ``reset(seed=s)`` reseeds; ``reset()`` goes on."""

    name = "random"

    def __init__(self, env, *, seed=0):
        self._space = copy.deepcopy(env.action_space)
        self._space.seed(int(seed))

    def reset(self, *, seed=None):
        if seed is not None:
            self._space.seed(int(seed))

    def __call__(self, observation, info):
        return self._space.sample()


class FailureMemory:
    """The points of the picks that failed since the last success, so that a policy does not
    repeat a pick the pile will answer the same way. Call :meth:`update` with each step's
    ``info`` before planning, and :meth:`chose` with the action returned."""

    def __init__(self, coding):
        self._coding = coding
        self.points = []
        self._last = None

    def update(self, info):
        """Take in a step's ``info``; returns what it said of the last action: ``None`` (no news),
        ``"cleared"`` (a success or a reset: the points are forgotten) or ``"failed"``."""
        last, self._last = self._last, None
        if info is None:  # no news: keep what is known
            return None
        if info.get("reason", "reset") in ("reset", "picked"):
            self.points = []
            return "cleared"
        if last is not None:
            self.points.append(last)
        return "failed"

    def chose(self, action):
        self._last = self._coding.decode(action).point
        return action


class OraclePolicy:
    """Plans on the ground truth (``info["state"]``) with the simulator's own geometry: the
    ceiling of what planning with :func:`scenes.grasps.plan` can do.

    Targets are tried from the highest part down (the paper's height strategy); the first
    one with a grasp nothing blocks, away from the picks that failed since the last success
    (:class:`FailureMemory`), is picked. With none, the highest part is tried straight down
    from above (a pick that will fail with its reason).
    """

    name = "oracle"
    gives_up = True  # binpick.picking.run_policy ends a bin when only a blind pick is left

    def __init__(self, env):
        self._env = env.unwrapped
        self._memory = FailureMemory(self._env.coding)
        self.planned = None  # the last call found a grasp (False: it fell back to a blind pick)

    def reset(self, *, seed=None):
        self._memory.update({"reason": "reset"})

    def __call__(self, observation, info):
        self._memory.update(info)
        return self._memory.chose(self._act(info))

    def _act(self, info):
        env = self._env
        state = info["state"]
        present = np.nonzero(state["present"])[0]
        if len(present) == 0:
            raise InputError("oracle: the bin is empty; nothing to pick (the episode has ended)")
        names = [env.recipe.parts[int(k)].part for k in state["kind"][present]]
        poses = state["poses"][present]
        snapshot = Snapshot(tuple(Instance(n, name, T) for n, (name, T) in enumerate(zip(names, poses))),
                            tuple(int(i) for i in present))
        parts = env.parts
        tops = [top_height(parts[name], T) for name, T in zip(names, poses)]
        order = np.argsort(tops, kind="stable")[::-1]
        physics, bodies = env.physics.world(snapshot)
        try:
            for k in order:
                for pick in plan(parts[names[k]], poses[k], env.coding.kind, WorldRays(physics, bodies[k]),
                                 gripper=env.physics.gripper, inner_size=env.recipe.bin.inner_size,
                                 avoid=self._memory.points):
                    try:
                        action = env.coding.encode(pick)
                    except InputError:
                        continue
                    self.planned = True
                    return action
        finally:
            physics.close()
        self.planned = False
        return blind_action(env.coding, poses[order[0]][:3, 3] + [0, 0, tops[order[0]] - poses[order[0]][2, 3]])


def blind_action(coding, point):
    """The action straight down onto ``point`` ((3,) world, clipped into the workspace), the
    jaw opened wide: what a policy does that has found no grasp."""
    lx, ly, h = coding.inner_size
    p = np.clip(np.asarray(point, dtype=np.float64), [-lx / 2, -ly / 2, 0.0], [lx / 2, ly / 2, h + HEAP_MARGIN])
    pick = Pick(coding.kind, p, np.array([0.0, 0.0, -1.0]), 0.0, JAW_MAX_OPENING if coding.kind != "suction" else 0.0)
    return coding.encode(pick)
