"""Pick actions: what a policy asks the gripper to do, and their normalised coding.

Every action is a point in ``[-1, 1]^n`` (a Gymnasium ``Box``); :class:`ActionCoding` maps it
to world units over the bin's workspace and back. World frame: z up, origin at the bin
floor's centre (``sim.physics``).

Suction (n = 5)::

    a[0]  x of the contact point          -lx/2 .. lx/2 m (the bin's inner footprint)
    a[1]  y of the contact point          -ly/2 .. ly/2 m
    a[2]  z of the contact point          0 .. bin height + HEAP_MARGIN m
    a[3]  tilt of the approach            0 .. MAX_TILT_DEG from straight down
    a[4]  azimuth of the tilt             -180 .. 180 deg, from world +x towards +y

Parallel jaw (n = 7): the same five for the grasp centre (the point midway between the
finger pads at the depth they close), then::

    a[5]  yaw of the closing axis         -90 .. 90 deg about the approach (a half turn is the same grasp)
    a[6]  opening width                   0 .. JAW_MAX_OPENING m before closing

The approach is the direction the tool travels: ``(sin t cos p, sin t sin p, -cos t)``. The
yaw is measured from the reference axis: world +x with its approach component removed.
"""

import math
from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError
from scenes.grasps import JAW_MAX_OPENING, MAX_TILT_DEG, Pick

KINDS = ("suction", "parallel_jaw")
HEAP_MARGIN = 0.05  # m above the rim: a full bin heaps


@dataclass(frozen=True)
class ActionCoding:
    """The normalised action coding of one gripper over one bin.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    inner_size : (3,) tuple of float
        The bin's inner size, metres (``scenes.recipe.BinSpec.inner_size``).
    """

    kind: str
    inner_size: tuple

    def __post_init__(self):
        if self.kind not in KINDS:
            raise InputError(f"gripper {self.kind!r}; expected one of {', '.join(KINDS)}")

    @property
    def size(self):
        return 5 if self.kind == "suction" else 7

    def space(self):
        """The Gymnasium ``Box`` of the actions: ``[-1, 1]^size``, float32."""
        from gymnasium import spaces

        return spaces.Box(-1.0, 1.0, shape=(self.size,), dtype=np.float32)

    def decode(self, action):
        """:class:`Pick` of a normalised ``action``; raises ``InputError`` for a wrong shape, a
        NaN or a value outside ``[-1, 1]``."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.size,):
            raise InputError(f"action of shape {a.shape}; expected ({self.size},) for the {self.kind} gripper")
        if not np.all(np.isfinite(a)):
            raise InputError(f"action {np.round(a, 4).tolist()}: not finite; expected {self.size} numbers in [-1, 1]")
        if np.any(np.abs(a) > 1.0 + 1e-6):
            bad = int(np.argmax(np.abs(a)))
            raise InputError(f"action[{bad}] = {a[bad]:.4g}; expected every value in [-1, 1] (the action space)")
        a = np.clip(a, -1.0, 1.0)
        lx, ly, h = self.inner_size
        point = np.array([a[0] * lx / 2, a[1] * ly / 2, (a[2] + 1) / 2 * (h + HEAP_MARGIN)])
        tilt = (a[3] + 1) / 2 * math.radians(MAX_TILT_DEG)
        azimuth = a[4] * math.pi
        approach = np.array([math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth), -math.cos(tilt)])
        if self.kind == "suction":
            return Pick("suction", point, approach)
        return Pick("parallel_jaw", point, approach, yaw=float(a[5] * math.pi / 2),
                    width=float((a[6] + 1) / 2 * JAW_MAX_OPENING))

    def encode(self, pick):
        """The normalised action (``(size,) float32``) of a :class:`Pick`; raises ``InputError``
        when it lies outside the workspace (a point outside the bin, a tilt over
        :data:`MAX_TILT_DEG`, an opening over :data:`JAW_MAX_OPENING`)."""
        if pick.kind != self.kind:
            raise InputError(f"pick of kind {pick.kind!r}; this coding is for the {self.kind} gripper")
        lx, ly, h = self.inner_size
        p = np.asarray(pick.point, dtype=np.float64)
        d = np.asarray(pick.approach, dtype=np.float64)
        d = d / np.linalg.norm(d)
        tilt = math.acos(float(np.clip(-d[2], -1.0, 1.0)))
        azimuth = math.atan2(d[1], d[0]) if tilt > 1e-9 else 0.0
        a = [2 * p[0] / lx, 2 * p[1] / ly, 2 * p[2] / (h + HEAP_MARGIN) - 1,
             2 * tilt / math.radians(MAX_TILT_DEG) - 1, azimuth / math.pi]
        if self.kind == "parallel_jaw":
            yaw = (pick.yaw + math.pi / 2) % math.pi - math.pi / 2  # a half turn is the same grasp
            a += [yaw / (math.pi / 2), 2 * pick.width / JAW_MAX_OPENING - 1]
        a = np.array(a)
        names = ("x", "y", "z", "tilt", "azimuth", "yaw", "width")
        if not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1.0 + 1e-9):
            bad = int(np.nanargmax(np.where(np.isfinite(a), np.abs(a), np.inf)))
            raise InputError(f"pick {names[bad]} outside the workspace (normalised {a[bad]:.3g}); expected [-1, 1]")
        return np.clip(a, -1.0, 1.0).astype(np.float32)
