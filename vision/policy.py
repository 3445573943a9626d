"""The vision policy: picks from what the sensor's images show, through the paper's system.

For each ``images`` observation of ``binpick/BinPick-v0`` (``sim.env``): the maps from the six
images (``vision.maps``), recognition of every part kind of the recipe with its compiled tree
(``vision.recognize``), then targets in the paper's order (height: the recognised part whose
top is highest first; or area, or score), and for each target a grasp of its recognised pose
(``scenes.grasps.plan``) checked against the world model: the other recognised parts at
their poses, the dodecagonal prisms over the regions around it, and the bin's walls. The
first target with a free grasp is picked. With none (nothing recognised, or nothing free),
it falls back on the maps alone (:func:`region_pick`: the centre of the highest region,
along its mean normal), and says so in :attr:`last`.

It reads only the observation and what a user's cell knows: the CAD parts, the bin and the
rig the trees were compiled for, and the action coding.
"""

import time

import numpy as np
import trimesh

from scenes.errors import InputError
from scenes.grasps import MeshRays, bin_walls, placed, plan, top_height
from sim.actions import HEAP_MARGIN
from sim.policies import FailureMemory, blind_action
from sim.task import observation_from_images

STRATEGIES = ("height", "score")


class VisionPolicy:
    """``policy(observation, info) -> action`` from the images alone.

    Parameters
    ----------
    env : sim.env.BinPickEnv (or a wrapper of it)
        Its recipe's parts, bin and rig, its action coding and gripper; its observations must
        be ``images``.
    trees : dict of str to tree.tree_file.Tree, optional
        Per part name; compiled (and cached) for the env's rig and quality by default.
    strategy : str
        ``height`` (the paper's: the highest recognised part first) or ``score``.
    limit : int, optional
        Target regions the recognizer reads per part kind (default all).
    verify_mode, workers
        As ``vision.recognize.recognize``.
    min_score : float
        Detections scored lower are not picked.
    """

    name = "vision"

    def __init__(self, env, *, trees=None, strategy="height", limit=None, verify_mode="sweep", workers=None,
                 min_score=0.2, progress=None):
        env = env.unwrapped
        if env.task.obs_mode != "images":
            raise InputError(f"vision policy: the env's obs_mode is {env.task.obs_mode!r}; expected 'images'")
        if strategy not in STRATEGIES:
            raise InputError(f"strategy {strategy!r}; expected one of {', '.join(STRATEGIES)}")
        self._recipe = env.recipe
        self._parts = env.parts
        self._coding = env.coding
        self._gripper = env.physics.gripper
        self._trees = dict(trees) if trees is not None else compile_trees(env, progress=progress)
        missing = sorted(set(self._parts) - set(self._trees))
        if missing:
            raise InputError(f"vision policy: no tree for part {missing[0]!r}; expected one per part of the recipe")
        self._walls = bin_walls(self._recipe.bin.inner_size, self._recipe.bin.wall_thickness)
        self.strategy, self.limit, self.verify_mode, self.workers = strategy, limit, verify_mode, workers
        self.min_score = float(min_score)
        self._memory = FailureMemory(self._coding)
        self.last = {}

    def reset(self, *, seed=None):
        self._memory.update({"reason": "reset"})
        self.last = {}

    def __call__(self, observation, info=None):
        self._memory.update(info)
        return self._memory.chose(self._act(observation))

    def _act(self, observation):
        from vision.maps import compute_maps
        from vision.recognize import recognize

        t0 = time.perf_counter()
        if "images" not in observation:
            raise InputError(f"vision policy: observation with {sorted(observation)}; expected an images observation")
        cameras, lights = observation_from_images(observation, self._recipe)
        maps = compute_maps(observation["images"], cameras, lights, self._recipe.bin)
        T_world_cam = cameras[0].T_world_cam
        found = []  # (part name, T_world_obj, score, prisms)
        for name, part in self._parts.items():
            rec = recognize(maps, cameras[0], self._trees[name], part, self._recipe.bin, limit=self.limit,
                            verify_mode=self.verify_mode, workers=self.workers)
            found += [(name, T_world_cam @ d.T_cam_obj, float(d.score), rec.obstacles.get(i, []))
                      for i, d in enumerate(rec.detections) if d.score >= self.min_score]
        t1 = time.perf_counter()
        action, chosen = None, None
        for k in self._order(found):
            name, T, _, prisms = found[k]
            others = [placed(self._parts[n], T2) for j, (n, T2, _, _) in enumerate(found) if j != k]
            rim = self._recipe.bin.inner_size[2] + HEAP_MARGIN  # a region higher is the depth map's outlier
            rays = MeshRays(placed(self._parts[name], T, hulls=self._coding.kind != "suction"),
                            others + [prism_mesh(p) for p in prisms if p["z_max"] <= rim] + [self._walls])
            for pick in plan(self._parts[name], T, self._coding.kind, rays, gripper=self._gripper,
                             inner_size=self._recipe.bin.inner_size, limit=4, avoid=self._memory.points):
                try:
                    action = self._coding.encode(pick)
                except InputError:
                    continue
                chosen = k
                break
            if action is not None:
                break
        if action is None:
            action = region_pick(maps, cameras[0], self._coding, self._recipe.bin, avoid=self._memory.points)
        self.last = {"detections": len(found), "planned": chosen is not None,
                     "target": None if chosen is None else {"part": found[chosen][0], "T_world_obj": found[chosen][1],
                                                            "score": found[chosen][2]},
                     "recognition_s": t1 - t0, "planning_s": time.perf_counter() - t1}
        return action

    def _order(self, found):
        if self.strategy == "score":
            return sorted(range(len(found)), key=lambda k: -found[k][2])
        tops = [top_height(self._parts[n], T) for n, T, _, _ in found]
        return sorted(range(len(found)), key=lambda k: (-tops[k], -found[k][2]))


def compile_trees(env, *, progress=None):
    """``{part name: tree}`` for the env's parts, rig and quality (``tree.compile.cached_tree``)."""
    from tree.apparent import Sensor
    from tree.compile import cached_tree

    env = env.unwrapped
    sensor = Sensor.from_rig(env.recipe.rig, env.task.quality)
    trees = {}
    for name, part in env.parts.items():
        if progress is not None:
            progress(f"tree of {name}")
        trees[name], _ = cached_tree(part, sensor)
    return trees


def prism_mesh(prism):
    """``trimesh.Trimesh``: a world-model obstacle (``vision.world_model.obstacles``) as a solid."""
    xy = np.asarray(prism["footprint_xy"], dtype=np.float64)
    z0, z1 = float(prism["z_min"]), max(float(prism["z_max"]), float(prism["z_min"]) + 1e-4)
    return trimesh.convex.convex_hull(np.vstack([np.c_[xy, np.full(len(xy), z0)], np.c_[xy, np.full(len(xy), z1)]]))


def region_pick(maps, camera, coding, bin_spec, *, avoid=(), min_points=30):
    """The action of a pick without a model: the highest region (by the median height of its
    depth points, inside the bin's footprint) at its point nearest its centre, along its
    mean normal (tilted no further than the actions allow); regions whose centre is within
    ``scenes.grasps.AVOID_RADIUS`` of a point in ``avoid`` are passed over. Straight down on
    the bin's centre when no region has ``min_points`` depth points."""
    from scenes.grasps import AVOID_RADIUS, JAW_MAX_OPENING, Pick, approach_towards
    from vision.recognize import SceneRegions

    regions = SceneRegions(maps, camera)
    T = camera.T_world_cam
    lx, ly, _ = bin_spec.inner_size
    best = None
    for r in maps.regions:
        p = regions.points(r.label)
        if len(p) < min_points:
            continue
        w = p @ T[:3, :3].T + T[:3, 3]
        w = w[(np.abs(w[:, 0]) < lx / 2 - 0.005) & (np.abs(w[:, 1]) < ly / 2 - 0.005)]
        if len(w) < min_points:
            continue
        centre = w[int(np.argmin(np.linalg.norm(w[:, :2] - np.median(w[:, :2], axis=0), axis=1)))]
        if any(np.linalg.norm(centre - np.asarray(q)) <= AVOID_RADIUS for q in avoid):
            continue
        top = float(np.median(w[:, 2]))
        if best is None or top > best[0]:
            best = (top, centre, T[:3, :3] @ r.mean_normal)
    if best is None:
        return blind_action(coding, np.zeros(3))
    _, point, normal = best
    approach = approach_towards(-normal[None] / np.linalg.norm(normal))[0]
    width = JAW_MAX_OPENING if coding.kind != "suction" else 0.0
    try:
        return coding.encode(Pick(coding.kind, point, approach, 0.0, width))
    except InputError:
        return blind_action(coding, point)
