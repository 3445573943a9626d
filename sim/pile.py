"""The env's Physics: a pile as a pose snapshot, and the pybullet worlds built from it.

Every operation builds a fresh world from the snapshot (:func:`sim.drop.build_world`),
acts and reads the new snapshot back. pybullet's ``restoreState`` is not deterministic
afterwards; a world rebuilt from poses is, so the same snapshot and pick give the same
outcome in any process, and an episode replays from its seed and actions. The picks reuse
one pybullet client, emptied before each (:meth:`sim.physics.Physics.reset`: the same world,
bit for bit, as a new client's, without the connection's cost).
"""

from dataclasses import dataclass

import numpy as np

from scenes.grasps import DEFAULT_GRIPPER
from sim.drop import Instance, build_world, drop, substeps_for
from sim.physics import Physics
from sim.picking import simulate_pick


@dataclass(frozen=True)
class Snapshot:
    """The parts left in the bin.

    Attributes
    ----------
    instances : tuple of sim.drop.Instance
        Ids renumbered 0, 1, ... in order (what the renderer takes).
    ids : tuple of int
        The drop's instance id of each, so a part keeps its name through an episode.
    """

    instances: tuple
    ids: tuple

    def __len__(self):
        return len(self.instances)


class PilePhysics:
    """Drops, picks from and pictures the pile of one recipe.

    Parameters
    ----------
    recipe : scenes.recipe.SceneRecipe
    parts : dict of str to scenes.part.Part
    gripper : scenes.grasps.Gripper
    """

    def __init__(self, recipe, parts, gripper=DEFAULT_GRIPPER):
        self.recipe = recipe
        self.parts = parts
        self.gripper = gripper
        self._substeps = substeps_for(parts.values())
        self._client = None  # sim.physics.Physics the picks reuse; close() closes it

    def drop(self, seed):
        """``(Snapshot, sim.drop.DropResult)`` of the recipe dropped with ``seed``."""
        result = drop(self.recipe.replace(seed=int(seed)), parts=self.parts)
        return Snapshot(tuple(result.instances), tuple(i.id for i in result.instances)), result

    def world(self, snapshot):
        """``(sim.physics.Physics, bodies)``: a fresh world of ``snapshot``; the caller closes it."""
        return build_world(self.recipe, snapshot.instances, self.parts, substeps=self._substeps)

    def pick(self, snapshot, pick):
        """``(sim.picking.PickOutcome, Snapshot after, escaped)``: ``pick`` (scenes.grasps.Pick)
        simulated on ``snapshot``; the outcome's ``target`` and ``lifted`` index ``snapshot``.
        Parts the pick knocked out of the bin (their centre of mass off its inner footprint) leave
        the snapshot: no action reaches them; ``escaped`` holds their drop ids."""
        if self._client is None:
            self._client = Physics(self.recipe.physics, substeps=self._substeps)
        try:
            physics, bodies = build_world(self.recipe, snapshot.instances, self.parts, substeps=self._substeps,
                                          physics=self._client)
            outcome = simulate_pick(physics, bodies, pick, self.gripper)
            if not outcome.touched:  # decided by the sweep alone: nothing moved
                return outcome, snapshot, ()
            keep = [i for i in range(len(bodies)) if not (outcome.success and i == outcome.target)]
            poses = physics.poses([bodies[i] for i in keep])
        except BaseException:  # the world is half built or half simulated: the next pick connects afresh
            self.close()
            raise
        lx, ly, _ = self.recipe.bin.inner_size
        inside = (np.abs(poses[:, 0, 3]) < lx / 2) & (np.abs(poses[:, 1, 3]) < ly / 2)
        escaped = tuple(snapshot.ids[i] for i, ok in zip(keep, inside) if not ok)
        kept = [(i, T) for i, T, ok in zip(keep, poses, inside) if ok]
        after = tuple(Instance(n, snapshot.instances[i].part, T) for n, (i, T) in enumerate(kept))
        return outcome, Snapshot(after, tuple(snapshot.ids[i] for i, _ in kept)), escaped

    def __getstate__(self):  # a copy connects its own client when it first picks
        state = dict(self.__dict__)
        state["_client"] = None
        return state

    def close(self):
        """Close the client the picks reuse (harmless twice; a later pick connects again)."""
        if self._client is not None:
            self._client.close()
            self._client = None

    def view(self, snapshot, *, width=320, height=240):
        """``(H, 2W, 3) uint8``: pybullet's top and oblique views of the pile (``sim.preview``)."""
        from sim.preview import render_preview

        physics, _ = self.world(snapshot)
        try:
            return render_preview(physics, self.recipe.bin, width=width, height=height)
        finally:
            physics.close()


class WorldRays:
    """The simulator's own rays (pybullet's, on the collision shapes), for the ground-truth
    oracle's planning (``scenes.grasps.plan``): what the real pile blocks.

    Parameters
    ----------
    physics : sim.physics.Physics
    target : int
        The body to pick.
    reach : float
        Metres a ray is cast.
    """

    def __init__(self, physics, target, reach=1.0):
        self._physics, self._target, self._reach = physics, target, reach

    def __call__(self, origins, directions):
        p, cid = self._physics.engine, self._physics.client_id
        origins = np.asarray(origins, dtype=np.float64)
        ends = origins + self._reach * np.asarray(directions, dtype=np.float64)
        hits = p.rayTestBatch(origins.tolist(), ends.tolist(), physicsClientId=cid)
        dist = np.array([h[2] * self._reach if h[0] >= 0 else np.inf for h in hits])
        return dist, np.array([h[0] == self._target for h in hits])
