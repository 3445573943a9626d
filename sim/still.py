"""The pile held still around a pick: the parts nothing moving comes near are made static.

A pile in a bin is one island of touching bodies: Bullet integrates and solves all of it
while any body in it is awake, and the tool wakes the part it takes. A step of a 20-part
pile then costs 1.2-1.3 ms, against 0.05 ms with the held part alone moving among static
ones. A part only moves when something moving comes near it, so :class:`StillPile` holds
the others static (mass 0, asleep, colliding with the dynamic bodies only) and gives a part
its mass back the step a moving body's bounding box, grown by :data:`NEAR` and by how far it
can go in :data:`LOOK_AHEAD` steps, meets its own and its shape comes that near. The moving
bodies are the parts faster than the recipe's settle speeds, the movers (the tool and what
it holds) once they are, and the jaws always (their fingers move while the palm rests). A
part that has been slower than those speeds for the settle hold time, with no moving body
near it, is held still again: :func:`sim.picking.settle` would call it settled.

What this leaves out is a push passed on through a part at rest: a moving body reaches only
the parts its grown box meets, and those pass it on once they move faster than the settle
speeds (5 mm/s). It is checked after every step, but for the steps in which the movers alone
are dynamic and cannot reach a part held still.
"""

import math

import numpy as np

NEAR = 0.005  # m between bounding boxes, on top of LOOK_AHEAD steps of the moving body's speed
LOOK_AHEAD = 2  # steps: a body at 1.7 m/s (a fall of 15 cm) moves 7 mm a 1/240 s step
TOUCH = 0.001  # m: a contact point this near counts as touching (Bullet reports them up to its breaking threshold)
SPEED_SLACK = 0.5  # m/s, and
MAX_ACCELERATION = 20.0  # m/s^2: what a mover may gain while the checks are skipped (a dropped part falls at g)
DYNAMIC_GROUP, DYNAMIC_MASK = 1, -1  # pybullet's own for a dynamic body (btBroadphaseProxy Default, All)
STILL_GROUP, STILL_MASK = 2, 1  # a static part: it meets the dynamic bodies only, not the bin or other static parts


class StillPile:
    """The pile's parts (``bodies``: pybullet body ids) held still while ``movers`` move.

    Parameters
    ----------
    physics : sim.physics.Physics
    bodies : sequence of int
        The pile's parts.
    movers : sequence of int
        The tool and what it holds: never held still; moving once they move faster than the
        settle speeds, and always when they have links (the jaws' fingers).
    """

    def __init__(self, physics, bodies, movers):
        self.physics = physics
        self._bodies = [int(b) for b in bodies]
        self._movers = []
        self._links = {}  # body -> its links beyond the base (the jaws' fingers)
        s = physics.settings
        self._speeds = (s.settle_linear_speed, s.settle_angular_speed)
        self._hold = max(1, int(round(s.settle_hold_time / s.timestep)))
        self._look = LOOK_AHEAD * s.timestep
        self._still = {}  # body -> (mass, (3,) inertia diagonal, (2, 3) box)
        self._quiet = {}  # dynamic part -> steps it has been slower than the settle speeds
        self._boxes = np.zeros((0, 2, 3))  # the still parts' boxes, in the order of self._still
        self._skip = 0  # steps left before the next check (only the movers move, far from the still parts)
        self._skip_speed = 0.0  # m/s: the movers' speed bound the skip was worked out for
        self._first = False  # the next update is the first after start()
        self._calm = 0  # updates in a row in which every dynamic body was slower than the settle speeds
        for b in movers:
            self.add_mover(b)

    @property
    def still(self):
        """The parts held still now (body ids)."""
        return sorted(self._still)

    @property
    def calm(self):
        """Steps in a row (the last ones) in which every dynamic body, the movers and their
        joints included, was slower than the settle speeds: with the rest held still, the
        whole world was at rest."""
        return self._calm

    def start(self):
        """Begin: after the next step, every part but the movers that then touches another
        body (within :data:`TOUCH`, pressed in no deeper than twice the recipe's
        ``max_penetration``) and that no moving body comes near is held still at once. A world
        rebuilt from a settled pile's poses starts so (its first step, without warm-started
        contacts, shakes parts at up to 3 cm/s); a part placed in the air or deep in another
        does not, and stays dynamic until it comes to rest."""
        self._first = True
        self._skip = self._calm = 0

    def wake(self):
        """The movers are about to move (the lift): give back their mass to the parts near them."""
        self._skip = self._calm = 0
        if self._release_near([(b, *self._grown(b, 0.0, 0.0)) for b in self._movers]):
            self._refresh()

    def hold(self, body):
        """Hold ``body`` (one of the pile's parts, not a mover) still now, whatever is near it."""
        body = int(body)
        if body not in self._bodies or body in self._movers:
            raise ValueError(f"StillPile.hold: body {body}; expected one of the pile's parts {self._bodies} "
                             f"that is not a mover {self._movers}")
        self._skip = self._calm = 0
        if body not in self._still:
            self._hold_still(body)
            self._refresh()

    def add_mover(self, body):
        """``body`` is taken (the jaws closed on it) or is the tool: moving from now on, never held still."""
        body = int(body)
        self._skip = self._calm = 0
        if body in self._still:
            self._release(body)
            self._refresh()
        if body not in self._movers:
            self._movers.append(body)
            self._links[body] = self.physics.engine.getNumJoints(body, physicsClientId=self.physics.client_id)
        if body not in self._bodies:
            self._bodies.append(body)

    def remove(self, body):
        """``body`` (the tool, the picked part) is about to leave the world: the parts held still
        near it get their mass back (what rested on it must fall); call before removing it."""
        body = int(body)
        self._skip = self._calm = 0
        if self._release_near([(body, *self._grown(body, 0.0, 0.0))]):
            self._refresh()
        self._movers = [b for b in self._movers if b != body]
        self._bodies = [b for b in self._bodies if b != body]
        self._quiet.pop(body, None)
        if body in self._still:
            del self._still[body]
            self._refresh()

    def step(self, n=1):
        """Step the world ``n`` times, updating the parts held still after each."""
        for _ in range(n):
            self.physics.step()
            self.update()

    def update(self):
        """After a step: give back their mass to the parts a moving body comes near, and hold
        still the parts at rest that none comes near. A mover at rest (the cup on its part
        while the vacuum builds) is not moving; one with links (the jaws) always is. While only
        the movers are dynamic, far from every part held still, the next checks are skipped
        for as many steps as they cannot close the gap in (at their speeds plus
        :data:`SPEED_SLACK`, gaining :data:`MAX_ACCELERATION`)."""
        p, cid = self.physics.engine, self.physics.client_id
        lin_rest, ang_rest = self._speeds
        if self._skip > 0:
            self._skip -= 1
            fast, calm = False, True
            for b in self._movers:
                lin, ang = p.getBaseVelocity(b, physicsClientId=cid)
                lin, ang = math.hypot(*lin), math.hypot(*ang)
                fast = fast or lin + ang * self._reach(b, self._box(b)) > self._skip_speed
                calm = calm and lin < lin_rest and ang < ang_rest and self._joints_calm(b)
            if not fast:
                self._calm = self._calm + 1 if calm else 0
                return
            self._skip = 0  # a mover beat the speed the skip assumed: check now (and count this update there)
        first, self._first = self._first, False
        moving, movers, resting = [], [], []
        calm = not first
        for b in self._bodies:
            if b in self._still:
                continue
            (vx, vy, vz), (wx, wy, wz) = p.getBaseVelocity(b, physicsClientId=cid)
            lin, ang = math.sqrt(vx * vx + vy * vy + vz * vz), math.sqrt(wx * wx + wy * wy + wz * wz)
            calm = calm and lin < lin_rest and ang < ang_rest
            if b in self._movers:
                calm = calm and self._joints_calm(b)
                movers.append((b, *self._grown(b, lin, ang), lin, ang))
                if self._links[b] or lin >= lin_rest or ang >= ang_rest:
                    moving.append(movers[-1][:3])
            elif first and self._touching(b):
                self._quiet[b] = self._hold
                resting.append(b)
            elif lin >= lin_rest or ang >= ang_rest:
                self._quiet[b] = 0
                moving.append((b, *self._grown(b, lin, ang)))
            else:
                self._quiet[b] = self._quiet.get(b, 0) + 1
                if self._quiet[b] >= self._hold:
                    resting.append(b)
        changed = self._release_near(moving)
        self._calm = self._calm + 1 if calm and not changed else 0  # a part given its mass back may move
        if resting:
            boxes = np.array([self._box(b) for b in resting], dtype=np.float64).reshape(-1, 2, 3)
            for b in [b for b, close in zip(resting, self._near(resting, boxes, moving)) if not close]:
                self._hold_still(b)
                changed = True
        if changed:
            self._refresh()
        if self._still and movers and len(self._still) + len(self._movers) == len(self._bodies):
            self._skip = self._safe_steps(movers)

    def _safe_steps(self, movers):
        """Steps the movers (``(body, grown box, gap, m/s, rad/s)``, at rest or not) cannot
        reach a still part's box in."""
        grown = np.array([m[1] for m in movers], dtype=np.float64)  # (M, 2, 3)
        boxes = self._boxes
        apart = np.maximum(boxes[None, :, 0] - grown[:, None, 1], grown[:, None, 0] - boxes[None, :, 1])  # (M, N, 3)
        clearance = float(apart.max(axis=2).min())  # no shorter than the nearest boxes' widest gap on one axis
        if clearance <= 0.0:
            return 0
        p, cid = self.physics.engine, self.physics.client_id
        speed = max(self._speed(m[0], *p.getBaseVelocity(m[0], physicsClientId=cid)) for m in movers) + SPEED_SLACK
        self._skip_speed = speed
        # the time t to cover the clearance: speed * t + MAX_ACCELERATION * t^2 / 2 = clearance
        t = (math.sqrt(speed * speed + 2 * MAX_ACCELERATION * clearance) - speed) / MAX_ACCELERATION
        return max(0, int(t / self.physics.settings.timestep) - 1)

    def _joints_calm(self, body):
        """The joints of ``body`` (the jaws' fingers) slower than the settle speed."""
        n = self._links.get(body, 0)
        if not n:
            return True
        states = self.physics.engine.getJointStates(body, range(n), physicsClientId=self.physics.client_id)
        return all(abs(state[1]) < self._speeds[0] for state in states)

    def _touching(self, body):
        """``body`` touches another body, pressed into none deeper than twice ``max_penetration``."""
        points = self.physics.engine.getContactPoints(bodyA=body, physicsClientId=self.physics.client_id)
        if not points:
            return False
        deepest = min(point[8] for point in points)  # contactDistance, negative inside
        return -2.0 * self.physics.settings.max_penetration <= deepest <= TOUCH

    def _speed(self, body, lin, ang):
        """m/s: the fastest a point of ``body``'s box goes at base velocities ``lin``, ``ang``."""
        return math.hypot(*lin) + math.hypot(*ang) * self._reach(body, self._box(body))

    def restore(self):
        """Every part dynamic again, as it was built (the ones held still asleep: Bullet wakes what is hit)."""
        p, cid = self.physics.engine, self.physics.client_id
        for b in list(self._still):
            self._release(b, wake=False)
            p.changeDynamics(b, -1, activationState=p.ACTIVATION_STATE_SLEEP, physicsClientId=cid)
        self._refresh()
        self._skip = self._calm = 0

    # -- helpers ------------------------------------------------------------------------
    def _hold_still(self, body):
        p, cid = self.physics.engine, self.physics.client_id
        info = p.getDynamicsInfo(body, -1, physicsClientId=cid)
        self._still[body] = (info[0], tuple(info[2]), self._box(body))
        self._quiet.pop(body, None)
        p.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        p.changeDynamics(body, -1, mass=0.0, activationState=p.ACTIVATION_STATE_SLEEP, physicsClientId=cid)
        p.setCollisionFilterGroupMask(body, -1, STILL_GROUP, STILL_MASK, physicsClientId=cid)

    def _release(self, body, wake=True):
        p, cid = self.physics.engine, self.physics.client_id
        mass, inertia, _ = self._still.pop(body)
        p.changeDynamics(body, -1, mass=mass, localInertiaDiagonal=list(inertia), physicsClientId=cid)
        p.setCollisionFilterGroupMask(body, -1, DYNAMIC_GROUP, DYNAMIC_MASK, physicsClientId=cid)
        if wake:  # what held it up may be gone: a sleeping body would float
            p.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_WAKE_UP, physicsClientId=cid)
        self._quiet[body] = 0

    def _release_near(self, moving):
        """Give back their mass to the still parts near any of ``moving`` (``(body, grown box,
        gap)``); True if any was. The caller refreshes the boxes."""
        still = list(self._still)
        near = [b for b, close in zip(still, self._near(still, self._boxes, moving)) if close]
        for b in near:
            self._release(b)
        return bool(near)

    def _refresh(self):
        self._boxes = np.array([v[2] for v in self._still.values()], dtype=np.float64).reshape(-1, 2, 3)

    def _box(self, body):
        """``((3,), (3,))`` world box of ``body`` over all its links (the jaws' fingers hang below the palm)."""
        p, cid = self.physics.engine, self.physics.client_id
        lo, hi = p.getAABB(body, -1, physicsClientId=cid)
        for link in range(self._links.get(body, 0)):
            a, b = p.getAABB(body, link, physicsClientId=cid)
            lo, hi = tuple(map(min, lo, a)), tuple(map(max, hi, b))
        return lo, hi

    def _grown(self, body, lin, ang):
        """``(grown box, gap)``: ``body``'s box grown by ``gap``, :data:`NEAR` and how far its
        farthest point can go in :data:`LOOK_AHEAD` steps at ``lin`` m/s and ``ang`` rad/s."""
        box = self._box(body)
        gap = NEAR + self._look * (lin + ang * self._reach(body, box))
        lo, hi = box
        return [[x - gap for x in lo], [x + gap for x in hi]], gap

    def _reach(self, body, box):
        """Metres from ``body``'s base (what its angular velocity turns about) to its box's farthest corner."""
        at = self.physics.engine.getBasePositionAndOrientation(body, physicsClientId=self.physics.client_id)[0]
        return math.sqrt(sum(max(abs(lo - c), abs(hi - c)) ** 2 for lo, hi, c in zip(*box, at)))

    def _near(self, bodies, boxes, moving):
        """``(N,) bool``: each of ``bodies`` (their boxes ``(N, 2, 3)``) within its gap of one
        of ``moving`` (``(body, grown box, gap)``): the boxes first, then the shapes."""
        near = np.zeros(len(bodies), dtype=bool)
        if len(bodies) == 0 or not moving:
            return near
        grown = np.array([m[1] for m in moving], dtype=np.float64)  # (M, 2, 3)
        meet = ((grown[:, None, 0] <= boxes[None, :, 1]) & (grown[:, None, 1] >= boxes[None, :, 0])).all(axis=2)
        p, cid = self.physics.engine, self.physics.client_id
        for j, i in zip(*np.nonzero(meet)):
            if not near[i]:
                mover, _, gap = moving[j]
                near[i] = bool(p.getClosestPoints(mover, bodies[i], gap, physicsClientId=cid))
        return near
