"""The pybullet world: one client, a bin of static walls, and rigid parts.

Frames. A part's *object frame* (``scenes.part.Part``) has its origin at the centre of
mass. pybullet reports a body's pose in its *inertial frame*; we make the body frame
the part's principal-axes frame at the centre of mass (the hulls and visual mesh are
attached rotated by ``T_principal_obj``) so that the inertial frame is the body frame
and the diagonal inertia set from trimesh is exact. Ground truth is then
``T_world_obj = T_world_body @ T_principal_obj``, never the raw pybullet pose.
"""

import os
import sys
import weakref

import numpy as np

from scenes.decompose import hull_file
from scenes.errors import MissingDependencyError
from scenes.files import atomic_write_text, cache_dir
from scenes.transforms import invert_transform, make_transform, matrix_to_quat, quat_to_matrix, quats_to_matrices


def _pybullet():
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    # pybullet's import writes its build date to C-level stderr; keep stderr for our messages
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 2)
        os.close(null)
        import pybullet
    except ImportError as exc:  # pragma: no cover - a core dependency
        raise MissingDependencyError("pybullet is missing: pip install pybullet") from exc
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


def _disconnect(p, cid):
    try:
        p.disconnect(physicsClientId=cid)
    except p.error:  # already gone (pybullet at exit)
        pass


FLOOR_THICKNESS = 0.05  # m: a thin plate falling edge-first crossed a 10 mm floor in one step


class Physics:
    """Owns one pybullet DIRECT client; every call passes its id.

    Use as a context manager, or call :meth:`close`. Closing twice is harmless.

    Parameters
    ----------
    settings : scenes.recipe.PhysicsSettings
    substeps : int
        Bullet substeps per ``settings.timestep`` step (thin parts need shorter steps).
    """

    def __init__(self, settings, *, substeps=1):
        self._p = _pybullet()
        self.settings = settings
        self._cid = self._p.connect(self._p.DIRECT)
        self._finalizer = weakref.finalize(self, _disconnect, self._p, self._cid)  # a client nobody closed
        self._inertial = {}  # id(part) -> (part, mesh hash, mass, moments, T_principal_obj): kept across resets
        self.reset(substeps=substeps)

    def reset(self, *, substeps=None):
        """Empty the world, as a freshly connected client: the settings' engine parameters
        (``substeps`` Bullet substeps per step; None keeps the last), no bodies, no shapes.
        Cheaper than a new client (a pybullet connection costs 3-20 ms here)."""
        p, cid = self._p, self._cid
        if cid is None:
            raise ValueError("Physics.reset: the client is closed; make a new Physics")
        if substeps is not None:
            self._substeps = int(substeps)
        settings = self.settings
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        p.setPhysicsEngineParameter(
            fixedTimeStep=settings.timestep, numSolverIterations=settings.solver_iterations,
            deterministicOverlappingPairs=1, enableConeFriction=int(settings.cone_friction),
            contactBreakingThreshold=settings.contact_breaking_threshold, numSubSteps=self._substeps,
            physicsClientId=cid,
        )
        self._shapes = {}  # mesh hash -> (collision id, visual id)
        self.bodies = []  # body ids of parts, in insertion order
        self.bin_bodies = []
        self._T_principal_obj = {}  # part body id -> T_principal_obj

    # -- lifetime -----------------------------------------------------------------
    def close(self):
        if self._cid is not None:
            self._finalizer.detach()
            self._p.disconnect(physicsClientId=self._cid)
            self._cid = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @property
    def client_id(self):
        return self._cid

    @property
    def engine(self):
        """The pybullet module; pass :attr:`client_id` on every call."""
        return self._p

    # -- building -----------------------------------------------------------------
    def add_bin(self, spec):
        """Static walls and floor of an open box; returns ``T_world_bin`` (identity)."""
        p, cid = self._p, self._cid
        lx, ly, h = spec.inner_size
        t = spec.wall_thickness
        floor = max(t, FLOOR_THICKNESS)
        boxes = [  # (half extents, centre)
            ((lx / 2 + t, ly / 2 + t, floor / 2), (0, 0, -floor / 2)),
            ((t / 2, ly / 2 + t, h / 2), (lx / 2 + t / 2, 0, h / 2)),
            ((t / 2, ly / 2 + t, h / 2), (-lx / 2 - t / 2, 0, h / 2)),
            ((lx / 2, t / 2, h / 2), (0, ly / 2 + t / 2, h / 2)),
            ((lx / 2, t / 2, h / 2), (0, -ly / 2 - t / 2, h / 2)),
        ]
        # a wide ground so a part that escapes comes to rest and is reported, not lost
        ground = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
        ground_vis = p.createVisualShape(p.GEOM_BOX, halfExtents=(2.0, 2.0, 0.0005), rgbaColor=(0.82, 0.82, 0.8, 1),
                                         physicsClientId=cid)
        self.bin_bodies.append(p.createMultiBody(0, ground, ground_vis, basePosition=(0, 0, -floor),
                                                 physicsClientId=cid))
        for half, centre in boxes:
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=(0.55, 0.57, 0.6, 1),
                                      physicsClientId=cid)
            self.bin_bodies.append(p.createMultiBody(0, col, vis, basePosition=centre, physicsClientId=cid))
        for b in self.bin_bodies:
            self._set_contact(b)
        return np.eye(4)

    def add_part(self, part, T_world_obj, *, color=(0.8, 0.8, 0.8, 1.0)):
        """Add one rigid instance of ``part`` at ``T_world_obj`` ((4, 4)); returns its body id."""
        p, cid = self._p, self._cid
        _, key, mass, moments, T_principal_obj = self._inertia_of(part)
        col, vis = self._shape(part, key, T_principal_obj, color)
        T_world_body = np.asarray(T_world_obj) @ invert_transform(T_principal_obj)
        body = p.createMultiBody(
            baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
            basePosition=T_world_body[:3, 3].tolist(),
            baseOrientation=matrix_to_quat(T_world_body[:3, :3]).tolist(),
            useMaximalCoordinates=True, physicsClientId=cid,
        )
        p.changeDynamics(body, -1, mass=mass, localInertiaDiagonal=moments, physicsClientId=cid)
        self._set_contact(body)
        p.changeDynamics(body, -1, linearDamping=self.settings.linear_damping,
                         angularDamping=self.settings.angular_damping,
                         activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING, physicsClientId=cid)
        self.bodies.append(body)
        self._T_principal_obj[body] = T_principal_obj
        return body

    def _set_contact(self, body):
        s = self.settings
        self._p.changeDynamics(body, -1, lateralFriction=s.friction, rollingFriction=s.rolling_friction,
                               spinningFriction=s.spinning_friction, restitution=s.restitution,
                               physicsClientId=self._cid)

    def _inertia_of(self, part):
        """``(part, mesh hash, mass, moments list, T_principal_obj)``, worked out once per part."""
        entry = self._inertial.get(id(part))
        if entry is None or entry[0] is not part:
            moments, T_obj_principal = part.principal
            entry = (part, part.mesh_hash, part.mass, moments.tolist(), invert_transform(T_obj_principal))
            self._inertial[id(part)] = entry
        return entry

    def _shape(self, part, key, T_principal_obj, color):
        """``(collision shape, visual shape)`` of ``part`` (mesh hash ``key``) in this world."""
        if key not in self._shapes:
            p, cid = self._p, self._cid
            frame = dict(
                collisionFramePosition=[0.0, 0.0, 0.0],
                collisionFrameOrientation=matrix_to_quat(T_principal_obj[:3, :3]).tolist(),
            )
            col = p.createCollisionShape(p.GEOM_MESH, fileName=str(hull_file(part.mesh)), physicsClientId=cid,
                                         **frame)
            vis = p.createVisualShape(
                p.GEOM_MESH, fileName=str(visual_file(part.mesh)), rgbaColor=color,
                visualFramePosition=[0.0, 0.0, 0.0], visualFrameOrientation=frame["collisionFrameOrientation"],
                physicsClientId=cid,
            )
            self._shapes[key] = (col, vis)
        return self._shapes[key]

    # -- stepping and reading ---------------------------------------------------------
    def step(self, n=1):
        for _ in range(n):
            self._p.stepSimulation(physicsClientId=self._cid)

    def pose(self, body):
        """``T_world_obj`` (4, 4) float64 of a part body (object frame, not inertial)."""
        pos, orn = self._p.getBasePositionAndOrientation(body, physicsClientId=self._cid)
        T_world_body = make_transform(quat_to_matrix(orn), pos)
        return T_world_body @ self._T_principal_obj[body]

    def poses(self, bodies=None):
        """``T_world_obj`` of several part bodies, ``(N, 4, 4) float64`` (vectorised :meth:`pose`)."""
        bodies = self.bodies if bodies is None else bodies
        if not bodies:
            return np.zeros((0, 4, 4))
        states = [self._p.getBasePositionAndOrientation(b, physicsClientId=self._cid) for b in bodies]
        T_world_body = np.zeros((len(bodies), 4, 4))
        T_world_body[:, :3, :3] = quats_to_matrices(np.array([q for _, q in states]))
        T_world_body[:, :3, 3] = [p for p, _ in states]
        T_world_body[:, 3, 3] = 1.0
        return T_world_body @ np.stack([self._T_principal_obj[b] for b in bodies])

    def max_penetration(self):
        """Deepest interpenetration among all contacts, metres (0 when none)."""
        contacts = self._p.getContactPoints(physicsClientId=self._cid)
        depth = [-c[8] for c in contacts if c[1] in self._T_principal_obj or c[2] in self._T_principal_obj]
        return float(max([0.0] + depth))

    def camera_image(self, width, height, view, projection):
        """pybullet's software renderer: RGB ``(H, W, 3) uint8`` and segmentation ``(H, W) int32``
        (body id per pixel, -1 for background)."""
        p = self._p
        _, _, rgba, _, seg = p.getCameraImage(
            width, height, viewMatrix=view, projectionMatrix=projection, renderer=p.ER_TINY_RENDERER,
            physicsClientId=self._cid,
        )
        rgba = np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))
        seg = np.reshape(np.asarray(seg, dtype=np.int32), (height, width))
        return rgba[:, :, :3].copy(), seg


def visual_file(mesh):
    """Path of a cached OBJ of ``mesh`` (object frame) for pybullet's visual shapes."""
    from scenes.part import mesh_hash

    path = cache_dir() / "visual" / f"{mesh_hash(mesh)[:32]}.obj"
    if not path.is_file():
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(mesh.vertices).tolist()]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(mesh.faces).tolist()]
        atomic_write_text(path, "o part\n" + "\n".join(lines) + "\n")
    return path
