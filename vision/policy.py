"""The vision policy: picks from what the sensor's images show, through the paper's system.

For each ``images`` observation of ``binpick/BinPick-v0`` (``sim.env``): the maps from the six
images (``vision.maps``), recognition of every part kind of the recipe with its compiled tree
(``vision.recognize``), then targets in the paper's order (height: the recognised part whose
top is highest first; or score), and for each target the grasps of its recognised pose
(``scenes.grasps.plan``) that the world model leaves free: the other recognised parts at
their poses, the dodecagonal prisms over the regions around it, and the bin's walls.

The action is the first of, in this order (``last["source"]`` says which):

1. ``model``: a free grasp that the maps bear out (:func:`confirmed`: for suction, camera 0
   sees the contact point inside one face with room for the cup, at the planned depth, with
   the needles there along the face's normal; for the jaws, :func:`seen_free`: the fingers and
   the palm meet nothing the sensor saw, the part's own pixels at its recognised pose left out);
2. ``maps``: a pick from the maps alone (:func:`region_picks`: the middle of the largest whole
   patch of face of the highest region that is not the bin, along its needles; the jaws close
   across that region, as deep as the maps see room for the fingers, :func:`seen_free`);
3. ``model, unconfirmed``: the first free grasp the maps do not bear out;
4. ``blind``: straight down on the bin's centre. The benchmark runner
   (``binpick.picking.run_policy``) ends the bin there instead (``gives_up``), as it does for
   the oracle: 11 of 11 blind picks in the measured bins failed, all at the end of a bin (in the
   one looked at, the last part lay in a wall's shadow, out of the binary map; measured before
   failed detections were passed over, below).

The order is measured (DEVELOPERS.md, "The vision policy"): on 9 fresh bins of 20 parts, each
simulated on the true pile, the first free suction grasp of every detection was picked 24
of 24 times where the maps bore it out and 60 of 75 where they did not, and the maps' own
first 4 picks of 8 bins 30 of 30 times. With the jaws, over 30 tray bins with a free grasp
(fresh and part-way emptied), the grasps on recognised poses were picked 252 of 252 times where
the maps bore them out and 149 of 165 where they did not.

A detection whose pick failed is not picked again until the next success: the parts it puts
in the same place (``vision.recognize.same_place``), read again from the next images, are passed
over at every step of the order (a pick decided by the sweep alone leaves the pile as it was, so
the same wrong pose comes back). Measured (DEVELOPERS.md): where a detection's first grasp
failed, simulated on the true pile, its next grasp was picked 10 of 51 times with suction and 1
of 7 with the jaws. So a bin whose only detections left are ones that failed, with no maps pick,
is given up (step 4).

It reads only the observation and what a user's cell knows: the CAD parts, the bin and the
rig the trees were compiled for, and the action coding.
"""

import math
import time

import numpy as np
import trimesh

from scenes.errors import InputError
from scenes.grasps import DEFAULT_GRIPPER, PLAN_GROW, MeshRays, bin_walls, placed, plan, top_height
from sim.actions import HEAP_MARGIN
from sim.policies import FailureMemory, blind_action
from sim.task import observation_from_images
from vision.world_model import silhouette

STRATEGIES = ("height", "score")
POSE_MARGIN = PLAN_GROW  # m: the recognised pose may be this far off (scenes.grasps.plan)
CONFIRM_DEG = 15.0  # the needles over a planned cup within this of its face's normal
CONFIRM_DEPTH = 0.005  # m: and the depth there within this of the planned contact
ROOM_SLACK_PX = 2.0  # a cup planned to the edge of its face: the edge map's width and rounding
SEEN_TOLERANCE = 0.003  # m: a finger this far behind the surface camera 0 sees there meets it (stereo's bias: 1-3 mm)
UNLIT_TOLERANCE = 0.008  # m: the same off the binary map (in shadow, where the stereo depth strays; seen_free)
RAISE_STEP = 0.0025  # m: a jaw pick from the maps is raised at most this at a time until it is seen free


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
        Detections whose verification score (``Detection.checked``) is lower are not picked
        (the recognizer already reports those under ``vision.recognize.MIN_SCORE`` as regions
        not read).
    """

    name = "vision"
    gives_up = True  # binpick.picking.run_policy ends a bin when only a blind pick is left (nothing
    # recognised but what failed since the last success, nothing read from the maps)

    def __init__(self, env, *, trees=None, strategy="height", limit=None, verify_mode="sweep", workers=None,
                 min_score=0.0, progress=None):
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
        self._part_height = min(float(np.min(p.mesh.extents)) for p in self._parts.values())
        self._walls = bin_walls(self._recipe.bin.inner_size, self._recipe.bin.wall_thickness)
        self._wall_rays = MeshRays(self._walls)
        self.strategy, self.limit, self.verify_mode, self.workers = strategy, limit, verify_mode, workers
        self.min_score = float(min_score)
        self._memory = FailureMemory(self._coding)
        self._shapes = {name: (float(np.linalg.norm(p.mesh.extents)), np.asarray(p.mesh.vertices),
                               p.symmetry.rotations()) for name, p in self._parts.items()}  # for same_place
        self._failed = []  # (part name, T_world_obj) of the detections whose pick failed since the last success
        self.last = {}

    def reset(self, *, seed=None):
        self._memory.update({"reason": "reset"})
        self._failed = []
        self.last = {}

    def __call__(self, observation, info=None):
        self._remember(self._memory.update(info))
        return self._memory.chose(self._act(observation))

    def _remember(self, verdict):
        """After each step's ``verdict`` on the last action (``sim.policies.FailureMemory.update``):
        the target of a failed pick on a recognised pose is kept (:meth:`_failed_before`) until a
        pick succeeds or the bin is reset."""
        if verdict == "cleared":
            self._failed = []
        elif verdict == "failed" and self.last.get("target") is not None:
            self._failed.append((self.last["target"]["part"], self.last["target"]["T_world_obj"]))

    def _failed_before(self, name, T_world_obj):
        """A detection that puts its part where a failed pick's target was
        (``vision.recognize.same_place``)."""
        from vision.recognize import same_place

        return any(n == name and same_place(T_world_obj, U, *self._shapes[name]) for n, U in self._failed)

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
                      for i, d in enumerate(rec.detections) if d.checked >= self.min_score]
        t1 = time.perf_counter()
        room = face_room(maps)
        owns = {}  # detection -> the pixels it covers at its pose (the jaws' check, _borne_out)
        action, chosen, source, fallback = None, None, "blind", None
        for k in self._order(found):
            if self._failed_before(*found[k][:2]):
                continue
            for pick in self._model_picks(found, k):
                try:
                    encoded = self._coding.encode(pick)
                except InputError:
                    continue
                if self._borne_out(pick, k, found, maps, cameras[0], room, owns):
                    action, chosen, source = encoded, k, "model"
                    break
                if fallback is None:
                    fallback = (encoded, k)
            if action is not None:
                break
        if action is None:
            action = region_pick(maps, cameras[0], self._coding, self._recipe.bin, avoid=self._memory.points,
                                 part_height=self._part_height, gripper=self._gripper, room=room, blind=False,
                                 walls=self._wall_rays)
            source = "maps" if action is not None else source
        if action is None and fallback is not None:
            (action, chosen), source = fallback, "model, unconfirmed"
        if action is None:
            action = blind_action(self._coding, np.zeros(3))
        self.last = {"detections": len(found), "planned": source != "blind", "source": source,
                     "target": None if chosen is None else {"part": found[chosen][0], "T_world_obj": found[chosen][1],
                                                            "score": found[chosen][2]},
                     "recognition_s": t1 - t0, "planning_s": time.perf_counter() - t1}
        return action

    def _borne_out(self, pick, k, found, maps, camera, room, owns):
        """A grasp planned on detection ``k`` of ``found`` that the maps bear out: :func:`confirmed`
        (suction), or :func:`seen_free` with the part's own pixels at its recognised pose left out
        (the jaws; ``owns`` keeps each detection's pixels)."""
        if self._coding.kind == "suction":
            return confirmed(pick, maps, camera, room, self._gripper)
        if k not in owns:
            name, T_world_obj = found[k][:2]
            owns[k] = silhouette(self._parts[name].mesh, T_world_obj, camera) > 0
        return seen_free(pick, maps, camera, self._recipe.bin, self._gripper, walls=self._wall_rays, own=owns[k])

    def _model_picks(self, found, k):
        """Free grasps of detection ``k`` in the world model: the other detections, the prisms
        over the regions around it, the bin's walls."""
        name, T, _, prisms = found[k]
        others = [placed(self._parts[n], T2) for j, (n, T2, _, _) in enumerate(found) if j != k]
        rim = self._recipe.bin.inner_size[2] + HEAP_MARGIN  # a region higher is the depth map's outlier
        rays = MeshRays(placed(self._parts[name], T, hulls=self._coding.kind != "suction"),
                        others + [prism_mesh(p) for p in prisms if p["z_max"] <= rim] + [self._walls])
        return plan(self._parts[name], T, self._coding.kind, rays, gripper=self._gripper,
                    inner_size=self._recipe.bin.inner_size, limit=4, avoid=self._memory.points,
                    pose_margin=POSE_MARGIN)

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


def face_room(maps):
    """``(H, W) float32``: per pixel of camera 0, its distance in pixels to the nearest pixel of
    another region, of no region or of the edge map (0 on those): how much face around it the
    sensor saw whole."""
    import cv2

    labels = np.asarray(maps.labels)
    face = (labels > 0) & ~np.asarray(maps.edges.edges)
    step_v, step_u = labels[1:] != labels[:-1], labels[:, 1:] != labels[:, :-1]
    face[1:] &= ~step_v
    face[:-1] &= ~step_v
    face[:, 1:] &= ~step_u
    face[:, :-1] &= ~step_u
    return cv2.distanceTransform(np.pad(face, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]


def _patch(maps, camera, room, u, v):
    """``(v, u, room, z)`` of the face patch about pixel (u, v): the pixels within its room (at
    least 1 pixel) that have a depth, that room in metres at their median depth ``z``; ``None``
    off the image or with no depth there."""
    depth = np.asarray(maps.depth)
    H, W = depth.shape
    if not (0 <= u < W and 0 <= v < H):
        return None
    px = max(float(room[v, u]), 1.0)
    r = int(np.ceil(px))
    vv, uu = np.mgrid[max(0, v - r):min(H, v + r + 1), max(0, u - r):min(W, u + r + 1)]
    keep = (np.hypot(vv - v, uu - u) <= px) & np.isfinite(depth[vv, uu])
    if not np.any(keep):
        return None
    z = float(np.median(depth[vv[keep], uu[keep]]))
    return vv[keep], uu[keep], float(room[v, u]) * z / camera.K[0, 0], z


def _needle_normal(maps, camera, vv, uu):
    """World frame mean of the solved needles at the pixels, or ``None``."""
    needles = maps.needles[0]
    solved = needles.solved[vv, uu]
    if not np.any(solved):
        return None
    n = camera.T_world_cam[:3, :3] @ needles.normals[vv[solved], uu[solved]].mean(axis=0)
    norm = np.linalg.norm(n)
    return n / norm if norm > 1e-9 else None


def confirmed(pick, maps, camera, room, gripper=DEFAULT_GRIPPER):
    """A suction grasp planned on a recognised pose that the maps bear out: camera 0 sees the
    contact point inside one face with room for the cup (:func:`face_room`, at the depth
    there, less :data:`ROOM_SLACK_PX`), at the planned depth (within :data:`CONFIRM_DEPTH`), with the needles there
    within :data:`CONFIRM_DEG` of the face's normal (the reverse approach)."""
    (uv,), (z_plan,) = camera.project(np.asarray(pick.point)[None])
    if z_plan <= 0 or not np.all(np.isfinite(uv)):
        return False
    patch = _patch(maps, camera, room, int(round(uv[0])), int(round(uv[1])))
    if patch is None:
        return False
    vv, uu, metres, z = patch
    if metres + ROOM_SLACK_PX * z / camera.K[0, 0] < gripper.cup_radius or abs(z - z_plan) > CONFIRM_DEPTH:
        return False
    normal = _needle_normal(maps, camera, vv, uu)
    return normal is not None and float(normal @ -np.asarray(pick.approach)) >= np.cos(np.radians(CONFIRM_DEG))


def region_pick(maps, camera, coding, bin_spec, *, avoid=(), part_height=0.02, gripper=DEFAULT_GRIPPER, room=None,
                blind=True, walls=None):
    """The action of a pick without a model (:func:`region_picks`' first); with none, straight
    down on the bin's centre (``None`` if not ``blind``)."""
    picks = region_picks(maps, camera, coding.kind, bin_spec, avoid=avoid, part_height=part_height,
                         gripper=gripper, room=room, walls=walls)
    for pick in picks:
        try:
            return coding.encode(pick)
        except InputError:
            continue
    return blind_action(coding, np.zeros(3)) if blind else None


def region_picks(maps, camera, kind, bin_spec, *, avoid=(), part_height=0.02, gripper=DEFAULT_GRIPPER, room=None,
                 walls=None):
    """Picks from the maps alone, highest first: one per region that is not the bin's
    (``vision.recognize.bin_regions``) and has room for the cup, or is narrow enough for the
    jaws to open across.

    A region's pick is at its pixel of most room (:func:`face_room`: the middle of the largest
    patch of face the sensor saw whole), where that room, in metres at the depth there, is at
    least the cup's radius (suction; the jaws need none); along the needle map's mean normal
    over that patch, tilted no further than the actions allow. The jaws close
    across the region (:func:`_across`): along its narrowest direction square to the approach,
    opened to its extent there (at least ``part_height``) and the clearance each side, half of
    ``part_height`` below that point, raised (by at most :data:`RAISE_STEP` at a time) up to
    one such step short of that point until the fingers and the palm reach only space the maps
    see free (:func:`seen_free`); a region wider than the jaws open, or whose fingers meet
    something seen even there, is passed over. Regions are ordered by that point's height (the paper's height strategy).
    Picks whose point (the jaws': the grasp centre) is within ``scenes.grasps.AVOID_RADIUS`` of
    a point in ``avoid`` (the points of failed actions, ``sim.policies.FailureMemory``) are
    passed over. ``walls`` (``scenes.grasps.MeshRays`` of the bin's walls, the jaws') is built
    from ``bin_spec`` when not given.

    Returns
    -------
    list of scenes.grasps.Pick
    """
    from scenes.grasps import AVOID_RADIUS, Pick, approach_towards
    from vision.recognize import SceneRegions, bin_regions

    regions = SceneRegions(maps, camera)
    on_bin = set(bin_regions(regions, bin_spec, part_height=part_height))
    room = face_room(maps) if room is None else room
    width = np.shape(maps.labels)[1]
    T, K = camera.T_world_cam, camera.K
    need = gripper.cup_radius if kind == "suction" else 0.0  # the jaws hold the region from its sides
    lx, ly, _ = bin_spec.inner_size
    if walls is None and kind != "suction":
        walls = MeshRays(bin_walls(bin_spec.inner_size, bin_spec.wall_thickness))
    found = []
    for r in maps.regions:
        if r.label in on_bin:
            continue
        pixels = regions.pixels(r.label)
        v, u = np.divmod(int(pixels[np.argmax(room.ravel()[pixels])]), width)
        patch = _patch(maps, camera, room, u, v)
        if patch is None or patch[2] < need:
            continue
        vv, uu, _, z = patch
        point = T[:3, :3] @ (z * np.linalg.solve(K, [u, v, 1.0])) + T[:3, 3]
        if abs(point[0]) >= lx / 2 or abs(point[1]) >= ly / 2:
            continue
        normal = _needle_normal(maps, camera, vv, uu)
        normal = T[:3, :3] @ np.asarray(r.mean_normal) if normal is None else normal
        if np.linalg.norm(normal) < 1e-9:
            continue
        approach = approach_towards(-normal[None] / np.linalg.norm(normal))[0]
        if kind == "suction":
            pick = Pick(kind, point, approach)
        else:
            pick = _across(regions.points(r.label) @ T[:3, :3].T + T[:3, 3], point, approach, part_height)
            pick = None if pick is None else _reaching(pick, point, maps, camera, bin_spec, gripper, walls)
        # a failed pick is remembered by its action's point (the jaws': the grasp centre, not the surface's)
        if pick is None or any(np.linalg.norm(pick.point - np.asarray(q)) <= AVOID_RADIUS for q in avoid):
            continue
        found.append((float(point[2]), pick))
    found.sort(key=lambda item: -item[0])
    return [pick for _, pick in found]


def _across(points, point, approach, part_height):
    """``scenes.grasps.Pick`` of the jaws across a region (world ``points``, (N, 3)) whose pick
    point is ``point`` (:func:`region_picks`' pixel of most room), closing square to ``approach``
    along the region's narrowest direction (its points' minor principal axis in that plane),
    opened to the region's extent along it (2nd to 98th percentile; at least ``part_height``,
    the parts' smallest extent: a region narrower is part of a face, a tube's lit strip) and
    ``scenes.grasps.JAW_CLEARANCE`` each side, centred on that extent, and half of
    ``part_height`` past ``point`` along the approach; None when that opening is wider than
    the jaws open (or the region has too few points).

    A heuristic of what the maps show: a region that is part of a face wider than the parts'
    smallest extent (a disc above a wider flange) gives an opening narrower than the part, which
    the fingers then meet (:func:`seen_free` sees it, where the sensor saw that face); and a
    region about as wide one way as the other has its minor axis set by noise (a square top may
    be held across its diagonal)."""
    from scenes.grasps import JAW_CLEARANCE, JAW_MAX_OPENING, Pick, reference_axis

    q = np.asarray(points, dtype=np.float64) - point
    if len(q) < 10:
        return None
    x = reference_axis(approach)
    y = np.cross(approach, x)
    ab = np.stack([q @ x, q @ y], axis=1)
    _, vecs = np.linalg.eigh(np.cov(ab.T))
    yaw = math.atan2(vecs[1, 0], vecs[0, 0])  # the minor axis
    closing = math.cos(yaw) * x + math.sin(yaw) * y
    lo, hi = np.percentile(q @ closing, [2, 98])
    width = max(float(hi - lo), part_height) + 2 * JAW_CLEARANCE
    if width > JAW_MAX_OPENING:
        return None
    centre = point + closing * float(hi + lo) / 2 + np.asarray(approach) * part_height / 2
    return Pick("parallel_jaw", centre, np.asarray(approach), yaw, width)


def _reaching(pick, surface, maps, camera, bin_spec, gripper, walls):
    """``pick`` (the jaws, from :func:`_across`) raised along its approach, by at most
    :data:`RAISE_STEP` at a time, until :func:`seen_free` (``walls``: its rays), at the highest
    one such step below the ``surface`` point (a close less than one step deep is not raised);
    None if never. Closing at the surface itself, the fingers' pads meet the part at its top edge
    and hold nothing below it: measured on 30 tray bins (DEVELOPERS.md), maps picks raised that
    far were picked 5 of 19 times, the others 82 of 97."""
    from scenes.grasps import Pick

    d = np.asarray(pick.approach)
    depth = float((np.asarray(pick.point) - np.asarray(surface)) @ d)  # how far below the surface it closes
    for below in np.linspace(depth, 0.0, int(np.ceil(depth / RAISE_STEP - 1e-9)) + 1)[:-1]:
        lifted = Pick(pick.kind, np.asarray(pick.point) - d * (depth - below), d, pick.yaw, pick.width)
        if seen_free(lifted, maps, camera, bin_spec, gripper, walls=walls):
            return lifted
    return None


FINGER_SAMPLES = 6  # depths along a finger, tip to palm, that seen_free checks


def seen_free(pick, maps, camera, bin_spec, gripper=DEFAULT_GRIPPER, *, walls=None, own=None):
    """A jaw pick whose tool meets nothing the sensor saw: its fingers, from their tips back
    along their length (:data:`FINGER_SAMPLES` depths), and the palm's underside (the outline
    of ``Gripper.jaw_outline``) lie in front of the surface camera 0's depth map sees at their
    pixels, or at most :data:`SEEN_TOLERANCE` behind it (:data:`UNLIT_TOLERANCE` off the binary
    map); and the planner's own test against the bin's walls passes (``scenes.grasps._free``
    with ``walls``, ``MeshRays`` of ``scenes.grasps.bin_walls``, made here if None: no ray of
    the outline's way in along the approach meets a wall before the grasp, and the tips stay
    above the floor). Space hidden behind a seen
    surface counts as taken; where nothing is seen (no depth, off the image) it counts as free.
    ``own`` ((H, W) bool, optional): camera 0's pixels that the part to be grasped covers at its
    recognised pose (:func:`vision.world_model.silhouette`); the tool there is not checked at all,
    as the part's own surface hides fingers that straddle it (the planner has checked them against
    the part at that pose). Whatever lies over the part inside that silhouette goes unchecked here
    too: only the world model (the other detections, the prisms over the regions around it)
    holds it.

    The binary map's pixels (``maps.labels`` > 0) are lit by all three lights, where the stereo
    depth is within 1-3 mm. In shadow the stereo matcher carries a part's depth out over the
    floor beside it: 5-11 mm out from a lone pipe's tube, the depth read 11-19 mm over the floor.
    With one tolerance everywhere, the jaws' tips at the tube's axis were taken for meeting it
    and raised until the pipe slipped out; with no depth off the binary map, the fingers landed
    on neighbours in shadow (DEVELOPERS.md has the measurements)."""
    from scenes.grasps import _free

    if walls is None:
        walls = MeshRays(bin_walls(bin_spec.inner_size, bin_spec.wall_thickness))
    if not _free([pick], walls, gripper)[0]:
        return False
    outline = gripper.jaw_outline(pick.width)
    tips = np.isclose(outline[:, 2], gripper.tip_depth)
    body = [outline[~tips]] + [outline[tips] - [0.0, 0.0, gripper.finger_length * k / (FINGER_SAMPLES - 1)]
                               for k in range(FINGER_SAMPLES)]
    tool = np.vstack(body) @ pick.tool_frame().T + np.asarray(pick.point)
    uv, z = camera.project(tool)
    depth = np.asarray(maps.depth)
    H, W = depth.shape
    u, v = np.round(uv[:, 0]), np.round(uv[:, 1])
    seen = (z > 0) & (u >= 0) & (u < W) & (v >= 0) & (v < H)
    vs, us, z = v[seen].astype(int), u[seen].astype(int), z[seen]
    if own is not None:
        other = ~np.asarray(own, dtype=bool)[vs, us]
        vs, us, z = vs[other], us[other], z[other]
    tolerance = np.where(np.asarray(maps.labels)[vs, us] > 0, SEEN_TOLERANCE, UNLIT_TOLERANCE)
    return not np.any(z > depth[vs, us] + tolerance)
