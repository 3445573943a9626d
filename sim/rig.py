"""The sensor rig: calibrated cameras (OpenCV convention), light sources and quality presets.

Camera frame (OpenCV): x to the image right, y down, z forward along the optical axis.
Pixel ``(u, v)`` has its centre at integer coordinates: the top-left pixel covers
``[-0.5, 0.5]^2``, so a centred principal point is ``((W - 1) / 2, (H - 1) / 2)``.
``T_world_cam`` maps camera-frame points into the world (z up, bin floor centre at the
origin). Mitsuba's camera looks along its +z with +x to the image *left* and +y up;
:func:`mitsuba_to_world` converts.

A light's ``direction`` is the unit vector from the scene *towards* the light (the ``s`` of
photometric stereo), not the direction light travels.
"""

import math
from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError

CV_TO_MITSUBA = np.diag([-1.0, -1.0, 1.0, 1.0])  # T_cvcam_mitsubacam: flip x and y


SAMPLERS = ("ldsampler", "multijitter", "stratified", "independent")


@dataclass(frozen=True)
class Quality:
    """How hard to render: image size, samples per pixel and path length.

    An image is the mean of ``passes`` renders of ``spp`` samples per pixel each, with
    seeds derived from the image's seed. ``spp`` must be a power of 4: Mitsuba's
    ``ldsampler``, ``multijitter`` and ``stratified`` round other counts (to 64, 35, 36...),
    and the LLVM backend splits a render into blocks of 16384 samples, so a count that does
    not divide 16384 leaves pixels whose samples are summed by two threads in a varying
    order, and images are no longer bitwise reproducible (measured: 36 spp differed between
    runs, 16 and 64 never did).
    """

    name: str
    width: int
    height: int
    spp: int
    max_depth: int
    sampler: str = "ldsampler"
    passes: int = 1

    def __post_init__(self):
        if not (isinstance(self.spp, int) and self.spp >= 1 and (self.spp & (self.spp - 1)) == 0
                and self.spp.bit_length() % 2 == 1):
            raise InputError(f"quality {self.name!r}: spp {self.spp!r}; expected a power of 4 (1, 4, 16, 64, 256, ...)")
        if self.sampler not in SAMPLERS:
            raise InputError(f"quality {self.name!r}: sampler {self.sampler!r}; expected one of {', '.join(SAMPLERS)}")
        for field in ("width", "height", "max_depth", "passes"):
            value = getattr(self, field)
            if not isinstance(value, int) or value < 1:
                raise InputError(f"quality {self.name!r}: {field} {value!r}; expected a positive integer")

    @property
    def total_spp(self):
        return self.spp * self.passes

    def to_dict(self):
        return {"name": self.name, "width": self.width, "height": self.height, "spp": self.spp,
                "max_depth": self.max_depth, "sampler": self.sampler, "passes": self.passes}


QUALITIES = {
    "preview": Quality("preview", 160, 120, 16, 3),
    # the default's size and depth at two passes of 16 multi-jittered samples: 14 s per
    # 30-part scene at 1.03% median noise, against 25 s and 0.58% (benchmarks/results/render.md)
    "fast": Quality("fast", 640, 480, 16, 3, "multijitter", passes=2),
    "default": Quality("default", 640, 480, 64, 3),
    "high": Quality("high", 1280, 960, 256, 4),
}


def quality(name):
    """The preset called ``name`` (``preview``, ``fast``, ``default`` or ``high``)."""
    if isinstance(name, Quality):
        return name
    if name not in QUALITIES:
        raise InputError(f"--quality {name!r}; expected one of {', '.join(QUALITIES)}")
    return QUALITIES[name]


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera.

    Attributes
    ----------
    name : str
    width, height : int
        Pixels.
    K : (3, 3) float64
        Intrinsics, pixels.
    T_world_cam : (4, 4) float64
        Camera (OpenCV) frame to world, metres.
    """

    name: str
    width: int
    height: int
    K: np.ndarray
    T_world_cam: np.ndarray

    @property
    def T_cam_world(self):
        from scenes.transforms import invert_transform
        return invert_transform(self.T_world_cam)

    @property
    def centre(self):
        """``(3,) float64``: the centre of projection in the world, metres."""
        return self.T_world_cam[:3, 3].copy()

    def project(self, points_world):
        """Pixels of world points.

        Parameters
        ----------
        points_world : (N, 3) float, metres.

        Returns
        -------
        uv : (N, 2) float64, pixels (OpenCV: u right, v down, pixel centres at integers).
        z : (N,) float64, metres along the optical axis (negative behind the camera).
        """
        p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        T = self.T_cam_world
        pc = p @ T[:3, :3].T + T[:3, 3]
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = (pc @ self.K.T)[:, :2] / z[:, None]
        return uv, z

    def pixel_rays(self):
        """Rays through every pixel centre, row-major.

        Returns
        -------
        origin : (3,) float64, world, metres.
        directions : (H*W, 3) float64, unit, world frame.
        z_per_metre : (H*W,) float64, the camera-z gained per metre along each ray (to turn
            a ray distance into z-depth).
        """
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64))
        pix = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], axis=1)
        d_cam = pix @ np.linalg.inv(self.K).T
        d_cam /= np.linalg.norm(d_cam, axis=1, keepdims=True)
        return self.centre, d_cam @ self.T_world_cam[:3, :3].T, d_cam[:, 2]

    @property
    def is_centred_pinhole(self):
        """Square pixels, no skew and the principal point at the image centre (what the
        renderers support)."""
        K = self.K
        centred = np.allclose(K[:2, 2], [(self.width - 1) / 2, (self.height - 1) / 2], atol=1e-9)
        return bool(centred and np.isclose(K[0, 0], K[1, 1]) and K[0, 1] == 0)

    def to_dict(self):
        return {"name": self.name, "width": self.width, "height": self.height, "K": self.K.tolist(),
                "T_world_cam": self.T_world_cam.tolist(), "convention": "opencv: x right, y down, z forward"}

    @classmethod
    def from_dict(cls, d, *, name="camera"):
        try:
            K = np.asarray(d["K"], dtype=np.float64)
            T = np.asarray(d["T_world_cam"], dtype=np.float64)
            width, height = int(d["width"]), int(d["height"])
            cam_name = str(d["name"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{name}: {exc!r}; expected name, width, height, K (3x3) and T_world_cam (4x4)") from None
        if K.shape != (3, 3) or T.shape != (4, 4) or not (np.isfinite(K).all() and np.isfinite(T).all()):
            raise InputError(f"{name}: K {K.shape} and T_world_cam {T.shape}; expected finite 3x3 and 4x4")
        if width < 1 or height < 1 or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InputError(f"{name}: size {width}x{height}, focal {K[0, 0]}, {K[1, 1]}; expected positive")
        return cls(cam_name, width, height, K, T)


@dataclass(frozen=True, eq=False)
class Light:
    """One light source of the rig.

    Attributes
    ----------
    name : str
    kind : str
        ``directional`` or ``point``.
    direction : (3,) float64
        Unit vector, world frame, from the bin floor centre towards the light.
    irradiance : float
        W/m^2 on a surface square to the light (a point light: at the floor centre).
    position : (3,) float64 or None
        World position of a point light, metres.
    """

    name: str
    kind: str
    direction: np.ndarray
    irradiance: float
    position: np.ndarray = None

    @property
    def intensity(self):
        """W/sr of a point light (irradiance times distance squared), else None."""
        if self.position is None:
            return None
        return self.irradiance * float(np.dot(self.position, self.position))

    def to_dict(self):
        d = {"name": self.name, "kind": self.kind, "direction": self.direction.tolist(),
             "irradiance": self.irradiance, "direction_convention": "from the scene towards the light"}
        if self.position is not None:
            d["position"] = self.position.tolist()
            d["intensity"] = self.intensity
        return d

    @classmethod
    def from_dict(cls, d, *, name="light"):
        try:
            direction = np.asarray(d["direction"], dtype=np.float64)
            position = None if d.get("position") is None else np.asarray(d["position"], dtype=np.float64)
            light = cls(str(d["name"]), str(d["kind"]), direction, float(d["irradiance"]), position)
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{name}: {exc!r}; expected name, kind, direction (3) and irradiance") from None
        if direction.shape != (3,) or abs(np.linalg.norm(direction) - 1) > 1e-6:
            raise InputError(f"{name}: direction {d['direction']!r}; expected a unit 3-vector")
        return light


def look_at(eye, target, up=(0.0, 1.0, 0.0)):
    """``T_world_cam`` (4, 4) float64 of an OpenCV camera at ``eye`` looking at ``target``,
    with world ``up`` pointing to the image top."""
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise InputError(f"camera at {eye.tolist()} looks along its up vector {up.tolist()}; expected them apart")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = eye
    return T


def intrinsics(width, height, fov_x_deg):
    """``K`` (3, 3) float64: square pixels, centred principal point, horizontal field of view."""
    f = (width / 2.0) / math.tan(math.radians(fov_x_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def build_rig(spec, preset):
    """Cameras and lights of a recipe's ``RigSpec`` at a quality preset.

    Returns
    -------
    cameras : tuple of Camera
        ``cam0`` at x = -baseline/2, ``cam1`` at +baseline/2, both at ``camera_height``
        looking at the floor centre, world +y to the image top.
    lights : tuple of Light
    """
    preset = quality(preset)
    K = intrinsics(preset.width, preset.height, spec.fov_x_deg)
    cameras = tuple(
        Camera(f"cam{i}", preset.width, preset.height, K.copy(),
               look_at((sign * spec.baseline / 2.0, 0.0, spec.camera_height), (0.0, 0.0, 0.0)))
        for i, sign in enumerate((-1.0, 1.0))
    )
    zen = math.radians(spec.light_zenith_deg)
    lights = []
    for i, az_deg in enumerate(spec.light_azimuths_deg):
        az = math.radians(az_deg)
        s = np.array([math.sin(zen) * math.cos(az), math.sin(zen) * math.sin(az), math.cos(zen)])
        position = s * spec.light_distance if spec.light_kind == "point" else None
        lights.append(Light(f"light{i}", spec.light_kind, s, float(spec.light_irradiance), position))
    return cameras, tuple(lights)


def mitsuba_to_world(camera):
    """``(4, 4) float64``: Mitsuba's camera frame to the world for an OpenCV ``camera``."""
    return camera.T_world_cam @ CV_TO_MITSUBA
