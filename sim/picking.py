"""One pick attempt, simulated in a pybullet world built from a pose snapshot.

The tool travels along the approach from :attr:`Gripper.start_distance` back along it. Its
way in is swept with rays from the tool's outline (the suction cup's rim and centre; the
jaw's finger tips and palm corners): a ray that meets a bin wall before the tool stops
fails the pick as ``collision``; the tool stops where its first ray meets a part or the
floor (it is force-limited: it does not push the pile aside on the way in), and at the
latest at the action's point (the jaws: there they close) or :attr:`Gripper.overshoot` past
it (the suction cup, feeling for a surface).

- **Suction**: the centre ray must end on a part, with the surface normal within
  :attr:`Gripper.seal_cone_deg` of the approach and every rim ray ending on the same part
  within :attr:`Gripper.seal_tolerance` of the centre's distance (the cup's bellows take up
  that much); otherwise ``no_seal`` (``nothing_there`` when the centre ends on the floor or
  nowhere). A sealed cup holds the part by a fixed constraint limited to
  :attr:`Gripper.suction_force`; when the part lags its place on the cup by
  :attr:`Gripper.slip_distance` (the load beat the vacuum) it is let go: ``slipped``.
- **Parallel jaw**: the gripper, opened to the action's width, is placed where the sweep
  stopped; its fingers close on prismatic joints, force-controlled
  (:attr:`Gripper.grip_force`), and hold by friction. The two fingers are geared to each
  other, as a parallel gripper's linkage keeps them: they travel at one rate, so they close
  symmetrically about the grasp centre, and a load along the closing axis is borne by the
  mechanism, not by the motors (without it the pair and its part slid along the axis as one,
  out past the palm, under gravity on a tilted approach). Bullet's gear ties the rates, not
  the positions, which drift apart by 0.4-1.8 mm over a close (a linkage's play); each finger
  stops where the two meet (a soft limit: up to 0.4 mm past). The close ends once the whole
  world has been at rest for the settle hold time, counted as the whole
  :attr:`Gripper.close_time`, as a hold does (:func:`_lift`): the creep under the settle speeds
  that the rest of the close would integrate is not simulated. Fingers closed on nothing:
  ``nothing_there``.

Then the tool lifts straight up by :attr:`Gripper.lift_height` and holds for
:attr:`Gripper.hold_time`. Success: the held part rose at least :attr:`Gripper.success_lift`
and is still held, and no other part rose more than :attr:`Gripper.other_lift_limit`
(``lifted_two``). The picked part leaves the world; the tool is removed, whatever it held is
let go, and the pile settles again (:func:`settle`).

From the grasp on, the parts that nothing moving comes near are held still
(:class:`sim.still.StillPile`): the pile is one island of touching bodies, which Bullet would
otherwise integrate and solve whole while the tool wakes any of it.
"""

import math
from dataclasses import dataclass

import numpy as np

from scenes.grasps import DEFAULT_GRIPPER  # the rules: scenes.grasps.Gripper
from scenes.transforms import invert_transform, make_transform, matrix_to_quat, quat_to_matrix
from sim.drop import pose_speeds
from sim.still import StillPile

REASONS = ("picked", "collision", "nothing_there", "no_seal", "slipped", "lifted_two")
TOOL_FORCE = 500.0  # N: the arm's hold on the tool
LINKAGE_FORCE = 500.0  # N: the jaw linkage's hold of one finger's travel to the other's
SUCTION_DWELL = 0.1  # s the cup rests on the part before the lift


@dataclass(frozen=True)
class PickOutcome:
    """What one pick did.

    Attributes
    ----------
    success : bool
    reason : str
        One of :data:`REASONS` (``picked`` on success).
    target : int
        Index (into the snapshot's bodies) of the part the tool took hold of or landed on; -1
        for none.
    lifted : tuple of int
        Indices of the other parts that rose more than the limit.
    cycle_time : float
        Simulated seconds: approach, grasp, lift and hold.
    rise : float
        Metres the target rose (0 without one).
    touched : bool
        The tool went into the world and time passed (False when the sweep alone decided:
        the pile is as it was, bit for bit).
    """

    success: bool
    reason: str
    target: int = -1
    lifted: tuple = ()
    cycle_time: float = 0.0
    rise: float = 0.0
    touched: bool = False


def sweep(physics, pick, outline, gripper, bodies):
    """Sweep the tool's ``outline`` ((K, 3) float64, tool frame) along the approach.

    Returns
    -------
    travel : float
        Metres along the approach from the start until the first ray meets a part or the
        floor, at most to the point (plus the overshoot for suction).
    wall : bool
        A ray met a bin wall within that travel.
    hits : list of (body id, distance, (3,) position, (3,) normal), one per outline point
        Body -1 where the ray met nothing.
    """
    p, cid = physics.engine, physics.client_id
    R = pick.tool_frame()
    d = np.asarray(pick.approach, dtype=np.float64)
    reach = gripper.start_distance + (gripper.overshoot if pick.kind == "suction" else 0.0)
    start = np.asarray(pick.point) - d * gripper.start_distance
    origins = start + outline @ R.T
    span = reach + gripper.tip_depth + 0.02
    rays = p.rayTestBatch(origins.tolist(), (origins + d * span).tolist(), physicsClientId=cid)
    hits = [(r[0], r[2] * span, np.array(r[3]), np.array(r[4])) for r in rays]
    floor = set(physics.bin_bodies[:2])  # the wide ground and the bin's floor slab (Physics.add_bin)
    parts = set(bodies)
    stops = [h[1] for h in hits if h[0] in parts or h[0] in floor]
    travel = min([reach] + stops)
    walls = set(physics.bin_bodies) - floor
    wall = any(h[0] in walls and h[1] <= travel + 1e-9 for h in hits)
    return travel, wall, hits


def simulate_pick(physics, bodies, pick, gripper=DEFAULT_GRIPPER):
    """Attempt ``pick`` (scenes.grasps.Pick) in ``physics`` holding the parts ``bodies`` (body
    ids, in snapshot order). Leaves the world with the picked part removed (on success) and
    the pile settled; returns :class:`PickOutcome`."""
    start_z = physics.poses(bodies)[:, 2, 3] if bodies else np.zeros(0)
    outline = gripper.suction_outline() if pick.kind == "suction" else gripper.jaw_outline(pick.width)
    travel, wall, hits = sweep(physics, pick, outline, gripper, bodies)
    approach_time = travel / gripper.approach_speed
    if wall:
        return PickOutcome(False, "collision", cycle_time=approach_time)
    grasp = _suction_grasp if pick.kind == "suction" else _jaw_grasp
    still = StillPile(physics, bodies, [])
    try:  # whatever happens, the pile is left dynamic
        failed, tool, held = grasp(physics, bodies, pick, gripper, travel, hits, still)
        if failed is not None:
            failed = PickOutcome(False, failed.reason, failed.target, cycle_time=approach_time + failed.cycle_time,
                                 touched=tool is not None)
            return _end(physics, bodies, failed, gripper, tool, still)
        lift_time, lost = _lift(physics, bodies, tool, held, gripper, still)
        return _end(physics, bodies, _judged(physics, bodies, held, lost, start_z, gripper,
                                             approach_time + held.grasp_time + lift_time), gripper, tool, still)
    finally:
        still.restore()


def _judged(physics, bodies, held, lost, start_z, gripper, cycle):
    """:class:`PickOutcome` of a lift that held ``held`` (``lost``: the grip let go)."""
    rise = physics.poses(bodies)[:, 2, 3] - start_z
    target = held.index
    others = tuple(int(i) for i in np.nonzero(rise > gripper.other_lift_limit)[0] if i != target)
    if lost or rise[target] < gripper.success_lift:
        result = PickOutcome(False, "slipped", target, others, cycle, float(rise[target]), True)
    elif others:
        result = PickOutcome(False, "lifted_two", target, others, cycle, float(rise[target]), True)
    else:
        result = PickOutcome(True, "picked", target, (), cycle, float(rise[target]), True)
    return result


@dataclass
class _Tool:
    body: int
    constraint: int  # holds the body to the world
    origin: np.ndarray  # (3,) world, where the constraint holds it
    R: np.ndarray  # (3, 3) R_world_tool


@dataclass
class _Held:
    index: int  # into bodies
    grasp_time: float
    constraint: int = -1  # suction only: the cup's hold on the part
    T_tool_body: np.ndarray = None


def _suction_grasp(physics, bodies, pick, gripper, travel, hits, still):
    """``(failure or None, _Tool or None, _Held or None)``; ``still`` (sim.still.StillPile)
    holds the pile still from the grasp on."""
    p, cid = physics.engine, physics.client_id
    centre = hits[0]
    index = {b: i for i, b in enumerate(bodies)}
    if centre[0] not in index or centre[1] > gripper.start_distance + gripper.overshoot + gripper.seal_tolerance:
        return PickOutcome(False, "nothing_there"), None, None
    target = index[centre[0]]
    if centre[1] > travel + gripper.seal_tolerance:  # the rim landed on something nearer
        return PickOutcome(False, "no_seal", target), None, None
    d = np.asarray(pick.approach)
    sealed = all(h[0] == centre[0] and abs(h[1] - centre[1]) <= gripper.seal_tolerance for h in hits[1:])
    if sealed:  # the surface under the rim: the plane through the rim's hits (pybullet's hit normals on
        rim = np.array([h[2] for h in hits[1:]])  # compound hulls are not the surface's)
        normal = np.linalg.svd(rim - rim.mean(axis=0))[2][2]
        cone = math.degrees(math.acos(min(1.0, abs(float(normal @ d)))))
        sealed = cone <= gripper.seal_cone_deg
    if not sealed:
        return PickOutcome(False, "no_seal", target), None, None
    R = pick.tool_frame()
    tip = np.asarray(pick.point) - d * gripper.start_distance + d * centre[1]
    col = p.createCollisionShape(p.GEOM_CYLINDER, radius=gripper.cup_radius, height=0.1,
                                 collisionFramePosition=[0, 0, -0.0505], physicsClientId=cid)
    tool = _tool(physics, p.createMultiBody(baseMass=1.0, baseCollisionShapeIndex=col, basePosition=tip.tolist(),
                                            baseOrientation=matrix_to_quat(R).tolist(), physicsClientId=cid), R, tip)
    part = bodies[target]
    p.setCollisionFilterPair(tool.body, part, -1, -1, 0, physicsClientId=cid)
    p.changeDynamics(part, -1, activationState=p.ACTIVATION_STATE_WAKE_UP, physicsClientId=cid)
    T_tool_body = invert_transform(make_transform(R, tip)) @ _body_pose(physics, part)
    con = p.createConstraint(tool.body, -1, part, -1, p.JOINT_FIXED, [0, 0, 0],
                             parentFramePosition=T_tool_body[:3, 3].tolist(), childFramePosition=[0, 0, 0],
                             parentFrameOrientation=matrix_to_quat(T_tool_body[:3, :3]).tolist(),
                             physicsClientId=cid)
    p.changeConstraint(con, maxForce=gripper.suction_force, physicsClientId=cid)
    still.add_mover(tool.body)
    still.add_mover(part)
    still.start()
    still.step(_steps(physics, SUCTION_DWELL))  # the cup evacuates
    return None, tool, _Held(target, SUCTION_DWELL, con, T_tool_body)


def _jaw_grasp(physics, bodies, pick, gripper, travel, hits, still):
    """``(failure or None, _Tool, _Held or None)``: the gripper placed where the sweep stopped,
    its fingers closed until the world is at rest or :attr:`Gripper.close_time` has passed;
    ``still`` (sim.still.StillPile) holds the pile still from then on."""
    p, cid = physics.engine, physics.client_id
    R = pick.tool_frame()
    d = np.asarray(pick.approach)
    centre = np.asarray(pick.point) - d * (gripper.start_distance - travel)
    w, t, f, L = pick.width / 2, gripper.finger_thickness, gripper.finger_width / 2, gripper.finger_length
    palm_h = 0.02
    zc = gripper.tip_depth - L / 2  # a finger's centre along the approach
    palm_z = gripper.tip_depth - L - palm_h / 2
    finger = p.createCollisionShape(p.GEOM_BOX, halfExtents=[t / 2, f, L / 2], physicsClientId=cid)
    palm = p.createCollisionShape(p.GEOM_BOX, halfExtents=[w + t, f, palm_h / 2], physicsClientId=cid)
    base = centre + R @ [0, 0, palm_z]
    body = p.createMultiBody(
        baseMass=0.5, baseCollisionShapeIndex=palm, basePosition=base.tolist(),
        baseOrientation=matrix_to_quat(R).tolist(),
        linkMasses=[0.05, 0.05], linkCollisionShapeIndices=[finger, finger], linkVisualShapeIndices=[-1, -1],
        linkPositions=[[w + t / 2, 0, zc - palm_z], [-w - t / 2, 0, zc - palm_z]],
        linkOrientations=[[0, 0, 0, 1]] * 2, linkInertialFramePositions=[[0, 0, 0]] * 2,
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2, linkParentIndices=[0, 0],
        linkJointTypes=[p.JOINT_PRISMATIC] * 2, linkJointAxis=[[-1, 0, 0], [1, 0, 0]],  # positive closes
        physicsClientId=cid)
    tool = _tool(physics, body, R, base)
    for link in (-1, 0, 1):
        p.changeDynamics(body, link, lateralFriction=gripper.finger_friction, physicsClientId=cid)
    # the linkage: finger 1 travels at finger 0's rate (a gear ratio of -1 in Bullet's sign: its row is
    # velocity A + ratio x velocity B = 0, with no position term)
    gear = p.createConstraint(body, 0, body, 1, p.JOINT_GEAR, [1, 0, 0], [0, 0, 0], [0, 0, 0], physicsClientId=cid)
    p.changeConstraint(gear, gearRatio=-1, maxForce=LINKAGE_FORCE, physicsClientId=cid)
    for j in (0, 1):  # a finger travels from open to the grasp centre, where the two meet
        p.changeDynamics(body, j, jointLowerLimit=-0.001, jointUpperLimit=w, physicsClientId=cid)
    still.add_mover(body)
    still.start()  # the jaws always count as moving: the parts near the fingers keep their mass
    for j in (0, 1):
        p.setJointMotorControl2(body, j, p.VELOCITY_CONTROL, targetVelocity=0.2, force=gripper.grip_force,
                                physicsClientId=cid)
    at_rest = _steps(physics, physics.settings.settle_hold_time)
    for k in range(_steps(physics, gripper.close_time)):  # closed once the world is at rest (as a hold, _lift)
        still.step()
        if min(still.calm, k + 1) >= at_rest:
            break
    gap = pick.width - sum(p.getJointState(body, j, physicsClientId=cid)[0] for j in (0, 1))
    touching = [set(c[2] for c in p.getContactPoints(bodyA=body, linkIndexA=j, physicsClientId=cid)) for j in (0, 1)]
    between = [i for i, b in enumerate(bodies) if b in touching[0] and b in touching[1]]
    if gap <= 0.001 or not between:
        return PickOutcome(False, "nothing_there", cycle_time=gripper.close_time), tool, None
    if len(between) > 1:  # the one nearest the grasp centre
        z = physics.poses([bodies[i] for i in between])[:, :3, 3]
        between = [between[int(np.argmin(np.linalg.norm(z - centre, axis=1)))]]
    still.add_mover(bodies[between[0]])
    return None, tool, _Held(between[0], gripper.close_time)


def _tool(physics, body, R, origin):
    """:class:`_Tool`: ``body`` held at ``origin`` with frame ``R`` by a stiff constraint to the world."""
    p, cid = physics.engine, physics.client_id
    con = p.createConstraint(body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], list(origin),
                             childFrameOrientation=matrix_to_quat(R).tolist(), physicsClientId=cid)
    p.changeConstraint(con, maxForce=TOOL_FORCE, physicsClientId=cid)
    return _Tool(body, con, np.asarray(origin, dtype=np.float64), R)


def _lift(physics, bodies, tool, held, gripper, still):
    """Lift the tool straight up and hold; ``(seconds, lost)``: lost when a suction grip slipped.
    The parts nothing moving comes near are held still (:class:`sim.still.StillPile`). A hold
    in which the whole world has been at rest for the settle hold time (``StillPile.calm``:
    every dynamic body, the tool, its part and the jaws' fingers included, slower than the
    settle speeds) ends there, counted as held for :attr:`Gripper.hold_time`. Bodies at rest
    under constant forces stay so, but for a creep under the settle speeds, which the rest of
    the hold would integrate: it is not simulated (measured in DEVELOPERS.md: the same outcomes
    on 443 replayed picks; the poses after them mm apart in the worst)."""
    p, cid = physics.engine, physics.client_id
    q = matrix_to_quat(tool.R).tolist()
    dt = physics.settings.timestep
    lift_steps = _steps(physics, gripper.lift_height / gripper.lift_speed)
    hold_steps = _steps(physics, gripper.hold_time)
    at_rest = _steps(physics, physics.settings.settle_hold_time)
    part = bodies[held.index] if held.constraint >= 0 else None
    offset = held.T_tool_body[:3, 3].tolist() if part is not None else None  # where the part's base sits on the cup
    lost = False
    still.wake()
    for k in range(lift_steps + hold_steps):
        rise = min(gripper.lift_height, (k + 1) * dt * gripper.lift_speed)
        p.changeConstraint(tool.constraint, (tool.origin + [0, 0, rise]).tolist(), q, maxForce=TOOL_FORCE,
                           physicsClientId=cid)
        still.step()
        done = min(still.calm, k - lift_steps + 1) >= at_rest  # at rest through that much of the hold itself
        if (k % 4 == 3 or done) and part is not None and not lost:
            at, turn = p.getBasePositionAndOrientation(tool.body, physicsClientId=cid)
            expected = p.multiplyTransforms(at, turn, offset, [0, 0, 0, 1], physicsClientId=cid)[0]
            where = p.getBasePositionAndOrientation(part, physicsClientId=cid)[0]
            if math.dist(expected, where) > gripper.slip_distance:
                p.removeConstraint(held.constraint, physicsClientId=cid)
                lost, done = True, False  # let go: no longer at rest
        if done:
            break
    return (lift_steps + hold_steps) * dt, lost


def _end(physics, bodies, outcome, gripper, tool, still):
    """Remove the tool (and the picked part), let the rest settle (the parts nothing moving
    comes near held still); returns ``outcome``. The caller gives the pile back its mass."""
    p, cid = physics.engine, physics.client_id
    if tool is not None:
        still.remove(tool.body)  # what leans on it gets its mass back first
        p.removeBody(tool.body, physicsClientId=cid)
    if outcome.success:
        still.remove(bodies[outcome.target])
        p.removeBody(bodies[outcome.target], physicsClientId=cid)
    rest = [b for i, b in enumerate(bodies) if not (outcome.success and i == outcome.target)]
    if tool is not None:
        settle(physics, rest, gripper.settle_time, still=still)
    return outcome


def settle(physics, bodies, max_time, *, still=None):
    """Step until every body in ``bodies`` moved slower than the settings' settle speeds
    over their hold time, or ``max_time`` simulated seconds passed; returns the seconds.
    With ``still`` (sim.still.StillPile), it steps the world and holds still what it may."""
    s = physics.settings
    every = max(1, int(round(0.02 / s.timestep)))
    hold = max(1, int(math.ceil(s.settle_hold_time / (every * s.timestep) - 1e-9)))
    history = [physics.poses(bodies)]
    steps = 0
    step = physics.step if still is None else still.step
    while steps * s.timestep < max_time:
        step(every)
        steps += every
        history = (history + [physics.poses(bodies)])[-hold - 1:]
        if len(history) > hold:
            lin, ang = pose_speeds(history[0], history[-1], hold * every * s.timestep)
            if np.all(lin < s.settle_linear_speed) and np.all(ang < s.settle_angular_speed):
                break
    return steps * s.timestep


def _steps(physics, seconds):
    return max(1, int(round(seconds / physics.settings.timestep)))


def _body_pose(physics, body):
    pos, orn = physics.engine.getBasePositionAndOrientation(body, physicsClientId=physics.client_id)
    return make_transform(quat_to_matrix(orn), pos)
