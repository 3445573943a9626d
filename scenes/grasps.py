"""Grasps of a part: the grippers' geometry, grasp candidates in the part's frame, and the
choice of one for a part placed among obstacles.

Both the ground-truth oracle (``sim.policies``) and the vision policy (``vision.policy``)
plan through :func:`plan`, from a pose and the obstacles they know of; the simulator
(``sim.picking``) applies the same :class:`Gripper`'s rules to the real pile.

Candidates are found once per part (:func:`suction_points`, :func:`jaw_pairs`) on the lone
part, by rays: a suction point is one whose cup rim, laid square to the surface, meets the
part within the seal tolerance all round (so not over a hole or an edge); a jaw pair is a
surface point and the point where the inward ray leaves the part through a face turned the
other way (within :data:`ANTIPODAL_DEG`), closer together than the jaw opens.
"""

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from scenes.errors import InputError

ANTIPODAL_DEG = 15.0
MAX_TILT_DEG = 45.0  # the actions' limit (sim.actions)
JAW_MAX_OPENING = 0.085  # m
JAW_CLEARANCE = 0.006  # m opened beyond the part on each side
FLOOR_CLEARANCE = 0.001  # m the finger tips keep above the floor
HULL_ALLOWANCE = 0.001  # m: the simulator's collision hulls lie up to this far inside the mesh (scenes.decompose)
PLAN_GROW = 0.002  # m: the tool's outline is grown by this against obstacles (Bullet's margin rounds hulls out)


@dataclass(frozen=True)
class Gripper:
    """The tools and the rules of a pick (SI units).

    Attributes
    ----------
    cup_radius : float
        Metres, of the suction cup's rim (its shaft is as wide).
    seal_tolerance : float
        Metres: the rim may meet the surface this much nearer or farther than the centre.
    seal_cone_deg : float
        Degrees between the surface normal and the reverse approach that still seal.
    rim_samples : int
    suction_force : float
        Newtons the vacuum holds (about 60 kPa on the cup).
    slip_distance : float
        Metres a held part may lag its place on the cup before it is lost.
    finger_thickness, finger_width, finger_length, tip_depth : float
        Metres: each finger's size along the closing axis, across it and along the approach,
        and how far the tips reach past the grasp centre.
    grip_force : float
        Newtons per finger.
    finger_friction : float
    close_time : float
        Seconds the fingers close for before the lift (the simulation stops sooner once the
        world is at rest, and counts the whole: ``sim.picking``).
    start_distance, approach_speed, lift_height, lift_speed, hold_time : float
        Metres, m/s, metres, m/s, seconds.
    overshoot : float
        Metres the suction cup may travel past the action's point looking for a surface (the
        jaws stop at their point: it is where they close).
    success_lift, other_lift_limit : float
        Metres.
    settle_time : float
        Seconds the pile may take to settle after the pick.
    """

    cup_radius: float = 0.006
    seal_tolerance: float = 0.0025
    seal_cone_deg: float = 25.0
    rim_samples: int = 16
    suction_force: float = 7.0
    slip_distance: float = 0.005
    finger_thickness: float = 0.006
    finger_width: float = 0.02
    finger_length: float = 0.05
    tip_depth: float = 0.008
    grip_force: float = 30.0
    finger_friction: float = 1.0
    close_time: float = 0.3
    start_distance: float = 0.3
    approach_speed: float = 0.3
    lift_height: float = 0.15
    lift_speed: float = 0.3
    hold_time: float = 1.0
    overshoot: float = 0.05
    success_lift: float = 0.10
    other_lift_limit: float = 0.05
    settle_time: float = 1.5

    def suction_outline(self, grow=0.0):
        """``(1 + rim_samples, 3) float64``, tool frame: the cup's centre then its rim (``grow``
        metres wider)."""
        angles = np.arange(self.rim_samples) * (2 * math.pi / self.rim_samples)
        r = self.cup_radius + grow
        rim = np.stack([r * np.cos(angles), r * np.sin(angles), np.zeros_like(angles)], axis=1)
        return np.vstack([np.zeros((1, 3)), rim])

    def jaw_outline(self, width, grow=0.0):
        """``(K, 3) float64``, tool frame (z along the approach, 0 at the grasp centre): the
        finger tips opened to ``width`` metres, then the palm's underside (``grow`` metres
        larger all round)."""
        w, t, f = width / 2, self.finger_thickness, self.finger_width / 2 + grow
        xs = (w - grow, w + t / 2, w + t + grow)
        tips = [(side * x, y, self.tip_depth) for side in (-1, 1) for x in xs for y in (-f, 0.0, f)]
        palm = [(x, y, self.tip_depth - self.finger_length) for x in np.linspace(-w, w, 5) for y in (-f, 0.0, f)]
        return np.array(tips + palm)


DEFAULT_GRIPPER = Gripper()


@dataclass(frozen=True)
class Pick:
    """One pick in world units.

    Attributes
    ----------
    kind : str
        ``suction`` or ``parallel_jaw``.
    point : (3,) float64
        World, metres: the suction contact point, or the jaw's grasp centre.
    approach : (3,) float64
        Unit, world: the direction the tool travels in.
    yaw : float
        Radians (jaws only): the closing axis about the approach, from :func:`reference_axis`.
    width : float
        Metres (jaws only): the opening before closing.
    """

    kind: str
    point: np.ndarray
    approach: np.ndarray
    yaw: float = 0.0
    width: float = 0.0

    def closing_axis(self):
        """``(3,) float64``, unit, world: the line the jaw's fingers close along."""
        x = reference_axis(self.approach)
        y = np.cross(self.approach, x)
        return math.cos(self.yaw) * x + math.sin(self.yaw) * y

    def tool_frame(self):
        """``(3, 3) float64`` R_world_tool: z along the approach, x along the closing axis."""
        z = np.asarray(self.approach, dtype=np.float64)
        x = self.closing_axis()
        return np.stack([x, np.cross(z, x), z], axis=1)


def reference_axis(approach):
    """``(3,) float64``, unit: world +x with its component along ``approach`` removed (world
    +y when the approach is along x)."""
    approach = np.asarray(approach, dtype=np.float64)
    for ref in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        x = ref - approach * float(ref @ approach)
        n = float(np.linalg.norm(x))
        if n > 1e-6:
            return x / n
    raise InputError(f"approach {approach.tolist()}: not a unit vector")  # pragma: no cover


@dataclass(frozen=True, eq=False)
class Candidates:
    """Grasp candidates of one part, object frame.

    Attributes
    ----------
    points : (M, 3) float64
        Metres: suction contact points, or jaw grasp centres.
    normals : (M, 3) float64
        Unit: the outward surface normal (suction), or the closing axis (jaws).
    widths : (M,) float64
        Metres between the jaw's contacts (0 for suction).
    """

    points: np.ndarray
    normals: np.ndarray
    widths: np.ndarray


_CACHE = {}


def candidates(part, kind, gripper=DEFAULT_GRIPPER, *, count=600, seed=0):
    """:class:`Candidates` of ``part`` (scenes.part.Part) for ``kind`` (``suction`` or
    ``parallel_jaw``), from ``count`` surface samples; cached per mesh, gripper and count."""
    key = (part.mesh_hash, kind, gripper, count, seed)
    if key not in _CACHE:
        if kind == "suction":
            _CACHE[key] = _suction_points(part.mesh, gripper, count, seed)
        elif kind == "parallel_jaw":
            _CACHE[key] = _jaw_pairs(part.mesh, gripper, count, seed)
        else:
            raise InputError(f"gripper {kind!r}; expected suction or parallel_jaw")
    return _CACHE[key]


def _samples(mesh, count, seed):
    points, faces = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return np.asarray(points, dtype=np.float64), np.asarray(mesh.face_normals[faces], dtype=np.float64)


def _first_hits(mesh, origins, directions):
    """Distance along each ray to its first hit on ``mesh`` (inf for none), and the hit's
    triangle (-1). trimesh casts with Embree where ``embreex`` is installed (a dependency on
    x86-64: the same hits as its own intersector on 8192 rays over 20 knob plates, and on
    every grasp candidate of the built-in parts, in 1/80 of the time)."""
    dist = np.full(len(origins), np.inf)
    tri = np.full(len(origins), -1)
    if len(origins) == 0:
        return dist, tri
    loc, ray, idx = mesh.ray.intersects_location(origins, directions, multiple_hits=False)
    if len(ray):
        dist[ray] = np.einsum("ij,ij->i", loc - origins[ray], directions[ray])
        tri[ray] = idx
    return dist, tri


def _rim_offsets(normals, radius, samples):
    """``(M, samples, 3)``: rim offsets in the plane square to each normal."""
    a = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    u = np.cross(normals, a)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(normals, u)
    ang = np.arange(samples) * (2 * math.pi / samples)
    return radius * (np.cos(ang)[None, :, None] * u[:, None] + np.sin(ang)[None, :, None] * v[:, None])


def _suction_points(mesh, gripper, count, seed):
    p, n = _samples(mesh, count, seed)
    back = 0.01
    rim = p[:, None] + _rim_offsets(n, gripper.cup_radius, gripper.rim_samples) + back * n[:, None]
    d = np.repeat(-n, gripper.rim_samples, axis=0)
    dist, _ = _first_hits(mesh, rim.reshape(-1, 3), d)
    ok = np.all(np.abs(dist.reshape(len(p), -1) - back) <= gripper.seal_tolerance - HULL_ALLOWANCE, axis=1)
    return Candidates(p[ok], n[ok], np.zeros(int(ok.sum())))


def _jaw_pairs(mesh, gripper, count, seed):
    """Each sample point's partner is where the other finger, closing along the sample's
    normal from beyond the part, first meets it (so a hollow part is held by its outside)."""
    p, n = _samples(mesh, count, seed)
    reach = JAW_MAX_OPENING
    dist, tri = _first_hits(mesh, p - n * reach, n)
    hit = tri >= 0
    opposite = np.zeros(len(p), dtype=bool)
    opposite[hit] = np.einsum("ij,ij->i", mesh.face_normals[tri[hit]], n[hit]) <= -math.cos(math.radians(ANTIPODAL_DEG))
    width = reach - dist
    ok = opposite & (width >= 0.004) & (width + 2 * JAW_CLEARANCE <= JAW_MAX_OPENING)
    centre = p - n * (width / 2)[:, None]
    return Candidates(centre[ok], n[ok], width[ok])


def collision_mesh(part):
    """``trimesh.Trimesh``, object frame: the part's collision hulls as the simulator holds them
    (``scenes.decompose``; concavities the hulls bridge are closed here too); cached."""
    from scenes.decompose import hull_file, read_hulls

    key = (part.mesh_hash, "hulls")
    if key not in _CACHE:
        hulls = [trimesh.Trimesh(v, f, process=False) for v, f in read_hulls(hull_file(part.mesh))]
        _CACHE[key] = trimesh.util.concatenate(hulls)
    return _CACHE[key]


def placed(part, T_world_obj, *, hulls=True):
    """``trimesh.Trimesh``, world: ``part`` at ``T_world_obj``: its mesh, and with ``hulls`` its
    collision hulls too (the simulator's rays meet one or the other first: the hulls bridge
    concavities, the mesh reaches past the shrunk hulls at thin edges)."""
    mesh = trimesh.util.concatenate([part.mesh, collision_mesh(part)]) if hulls else part.mesh.copy()
    mesh.apply_transform(np.asarray(T_world_obj, dtype=np.float64))
    return mesh


def top_height(part, T_world_obj):
    """Metres: the world z of ``part``'s highest point at ``T_world_obj`` (the paper's height
    strategy orders targets by it)."""
    T = np.asarray(T_world_obj, dtype=np.float64)
    return float((np.asarray(part.mesh.vertices) @ T[2, :3] + T[2, 3]).max())


def bin_walls(inner_size, wall_thickness):
    """``trimesh.Trimesh``: the bin's four walls (world frame, floor centre at the origin)."""
    lx, ly, h = inner_size
    t = wall_thickness
    boxes = []
    for half, centre in (((t / 2, ly / 2 + t, h / 2), (lx / 2 + t / 2, 0, h / 2)),
                         ((t / 2, ly / 2 + t, h / 2), (-lx / 2 - t / 2, 0, h / 2)),
                         ((lx / 2, t / 2, h / 2), (0, ly / 2 + t / 2, h / 2)),
                         ((lx / 2, t / 2, h / 2), (0, -ly / 2 - t / 2, h / 2))):
        box = trimesh.creation.box(extents=2 * np.array(half))
        box.apply_translation(centre)
        boxes.append(box)
    return trimesh.util.concatenate(boxes)


def approach_towards(direction):
    """``(M, 3)``: unit approaches as near ``direction`` ((M, 3), unit) as the tilt limit
    allows (straight down turned towards it by at most :data:`MAX_TILT_DEG`)."""
    down = np.array([0.0, 0.0, -1.0])
    tilt = np.arccos(np.clip(direction @ down, -1.0, 1.0))
    side = direction - down * (direction @ down)[:, None]
    norm = np.linalg.norm(side, axis=1, keepdims=True)
    side = np.where(norm > 1e-9, side / np.maximum(norm, 1e-12), [[1.0, 0.0, 0.0]])
    t = np.minimum(tilt, math.radians(MAX_TILT_DEG))[:, None]
    return np.cos(t) * down + np.sin(t) * side


class MeshRays:
    """Rays against a target part and its obstacles, all as meshes (what a policy believes).

    Each mesh is cast against alone, by the rays that pass through its bounding box: a ray's
    cost in trimesh's intersector is the triangles whose boxes meet the ray's box within the
    mesh's bounds, which over one mesh of a whole pile of detailed parts ran to thousands a
    ray (27 million pairs, gigabytes, for 8192 rays over 20 knob plates).

    Parameters
    ----------
    target : trimesh.Trimesh
        The part to pick, world frame.
    obstacles : sequence of trimesh.Trimesh
        Everything else, world frame (other parts, the bin's walls).
    """

    def __init__(self, target, obstacles=()):
        self._meshes = [target] + [m for m in obstacles if len(m.faces)]
        self._bounds = np.array([m.bounds for m in self._meshes], dtype=np.float64).reshape(-1, 2, 3)

    def __call__(self, origins, directions):
        """``(distance (K,) float64 metres, inf for none; on_target (K,) bool)`` of the first hit
        along each unit direction (a hit on the target and another mesh at the same distance
        counts as the target's)."""
        origins, directions = np.asarray(origins, dtype=np.float64), np.asarray(directions, dtype=np.float64)
        dist = np.full(len(origins), np.inf)
        first = np.full(len(origins), -1)
        for i, (mesh, box) in enumerate(zip(self._meshes, self._bounds)):
            rays = np.nonzero(_enter_box(origins, directions, box) < dist)[0]
            if len(rays):
                d, _ = _first_hits(mesh, origins[rays], directions[rays])
                nearer = d < dist[rays]
                dist[rays[nearer]], first[rays[nearer]] = d[nearer], i
        return dist, first == 0


def _enter_box(origins, directions, box, pad=1e-6):
    """``(K,)`` metres along each ray to where it enters ``box`` ((2, 3), grown by ``pad``): 0
    from inside, inf when it misses (the slab test)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / directions
        a, b = (box[0] - pad - origins) * inv, (box[1] + pad - origins) * inv
    a, b = np.nan_to_num(a, nan=-np.inf), np.nan_to_num(b, nan=np.inf)  # along an axis, inside its slab
    near, far = np.minimum(a, b).max(axis=1), np.maximum(a, b).min(axis=1)
    return np.where((far >= np.maximum(near, 0.0)), np.maximum(near, 0.0), np.inf)


AVOID_RADIUS = 0.01  # m: a grasp this near a point that failed is not tried again


def plan(part, T_world_obj, kind, rays, *, gripper=DEFAULT_GRIPPER, inner_size=None, limit=8, avoid=(),
         pose_margin=0.0):
    """Grasps of ``part`` at ``T_world_obj`` ((4, 4) float64) that nothing blocks, best first.

    Parameters
    ----------
    rays : callable(origins (K, 3), directions (K, 3)) -> (distance (K,), on_target (K,) bool)
        The first hit of each ray, in the world the policy knows (:class:`MeshRays`, or the
        simulator's own for the ground-truth oracle).
    inner_size : (3,) tuple of float, optional
        The bin's inner size: grasps whose point leaves its workspace are dropped.
    limit : int
        At most this many grasps (>= 0).
    avoid : sequence of (3,) float
        World points of picks that failed: grasps within :data:`AVOID_RADIUS` are dropped.
    pose_margin : float
        Metres the pose may be off (0 for the ground truth): a suction cup's rim grown by this
        (and by :data:`PLAN_GROW`) must not meet a wall of the part itself beside the face
        (:func:`_free`).

    Returns
    -------
    list of Pick
        Best first: least tilted, nearest the centre of mass; empty when none is free.
    """
    T = np.asarray(T_world_obj, dtype=np.float64)
    c = candidates(part, kind, gripper)
    if len(c.points) == 0:
        return []
    R, t = T[:3, :3], T[:3, 3]
    points, normals = c.points @ R.T + t, c.normals @ R.T
    if kind == "suction":
        approach = approach_towards(-normals)
        cone = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", -normals, approach), -1, 1)))
        keep = cone <= gripper.seal_cone_deg - 5.0
        yaw, width = np.zeros(len(points)), np.zeros(len(points))
    else:
        down = np.array([0.0, 0.0, -1.0])
        approach = down - normals * (normals @ down)[:, None]
        norm = np.linalg.norm(approach, axis=1, keepdims=True)
        keep = norm[:, 0] >= math.cos(math.radians(MAX_TILT_DEG))
        approach = approach / np.maximum(norm, 1e-12)
        width = np.minimum(c.widths + 2 * JAW_CLEARANCE, JAW_MAX_OPENING)
        yaw = np.array([_yaw(a, x) for a, x in zip(approach, normals)])
    if inner_size is not None:
        lx, ly, h = inner_size
        keep &= (np.abs(points[:, 0]) < lx / 2) & (np.abs(points[:, 1]) < ly / 2) & (points[:, 2] > 0)
    for q in avoid:
        keep &= np.linalg.norm(points - np.asarray(q, dtype=np.float64), axis=1) > AVOID_RADIUS
    order = np.nonzero(keep)[0]
    if len(order) == 0:
        return []
    off = points[order] - t
    along = np.einsum("ij,ij->i", off, approach[order])
    lever = np.linalg.norm(off - approach[order] * along[:, None], axis=1)
    tilt = np.degrees(np.arccos(np.clip(-approach[order, 2], -1, 1)))
    score = tilt / MAX_TILT_DEG + lever / max(part.diameter, 1e-9)
    order = order[np.argsort(score, kind="stable")]
    picks = [Pick(kind, points[i], approach[i], float(yaw[i]), float(width[i])) for i in order]
    found, chunk = [], max(2 * limit, 16)  # best first, until ``limit`` are free: the rays are the cost
    for s in range(0, len(picks), chunk):
        found += [pick for pick, ok in zip(picks[s:s + chunk], _free(picks[s:s + chunk], rays, gripper,
                                                                      pose_margin=pose_margin)) if ok]
        if len(found) >= limit:
            break
    return found[:limit]


def _yaw(approach, axis):
    x = reference_axis(approach)
    y = np.cross(approach, x)
    return math.atan2(float(axis @ y), float(axis @ x))


def _free(picks, rays, gripper, *, pose_margin=0.0, batch=8192):
    """``(M,) bool`` per pick: nothing blocks it. Suction: the cup's centre and rim rays end on
    the target within the seal tolerance, and a rim :data:`PLAN_GROW` wider (and one
    ``pose_margin`` wider) meets nothing else within the seal tolerance of the cup's reach or
    nearer; with a ``pose_margin``, those rims must not meet the target itself higher than
    the seal tolerance either (a wall of the part's own beside the face, which a pose off by
    that much puts under the cup). Jaws: no ray from the fingers' or the palm's outline meets
    anything before the grasp depth, and the tips stay above the floor."""
    if not picks:
        return np.zeros(0, dtype=bool)
    kind = picks[0].kind
    origins, ends_low = [], []
    for pick in picks:
        R = pick.tool_frame()
        if kind == "suction":
            rings = [PLAN_GROW] + ([pose_margin] if pose_margin > PLAN_GROW else [])
            outline = np.vstack([gripper.suction_outline()] + [gripper.suction_outline(g)[1:] for g in rings])
        else:  # the simulator's own rays too: a thin edge (a wall's rim) can pass between the grown ones
            outline = np.vstack([gripper.jaw_outline(pick.width), gripper.jaw_outline(pick.width, PLAN_GROW)])
        placed_outline = outline @ R.T
        origins.append(np.asarray(pick.point) - pick.approach * gripper.start_distance + placed_outline)
        ends_low.append((np.asarray(pick.point) + placed_outline)[:, 2].min())
    k = len(origins[0])
    origins = np.concatenate(origins)
    dirs = np.repeat(np.array([p.approach for p in picks]), k, axis=0)
    dist, on_target = np.empty(len(origins)), np.empty(len(origins), dtype=bool)
    for s in range(0, len(origins), batch):
        dist[s:s + batch], on_target[s:s + batch] = rays(origins[s:s + batch], dirs[s:s + batch])
    dist, on_target = dist.reshape(len(picks), k), on_target.reshape(len(picks), k)
    if kind == "suction":
        n = 1 + gripper.rim_samples
        reach = dist[:, :1]
        seal = (np.all(on_target[:, :n], axis=1) & np.isfinite(reach[:, 0])
                & np.all(np.abs(dist[:, :n] - reach) <= gripper.seal_tolerance - HULL_ALLOWANCE, axis=1))
        ring, own = dist[:, n:], on_target[:, n:]
        if pose_margin > 0:
            own = own & (ring >= reach - (gripper.seal_tolerance - HULL_ALLOWANCE))
        return seal & np.all(own | (ring > reach + gripper.seal_tolerance), axis=1)
    return (np.all(dist > gripper.start_distance + 2 * HULL_ALLOWANCE, axis=1)
            & (np.array(ends_low) >= FLOOR_CLEARANCE))
