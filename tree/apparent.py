"""Apparent shapes: what the bench's sensor sees of the part alone from each viewer direction.

A face is *detectable* where photometric stereo can determine its orientation: visible, lit by
all three light sources (cast shadows of the part on itself included), and bright and
square-on enough to pass the needle map's own tests (:func:`vision.needle.photometric_stereo`:
albedo times cosine at least ``min_radiance`` under every light, incidence and viewing angles
at most ``max_incidence_deg``). It is computed by casting rays from a pinhole camera at the
sensor's distance and focal length, looking at the part's mass centre, with the rig's light
directions fixed in the camera frame, as the sensor has them. A face's label bit ``X_i`` of
the paper's equation (1) is 1 when at least ``min_face_pixels`` of its pixels are detectable
(at most of a few rotations about the view: :func:`apparent_shapes`).

Frames: the object frame (the part's, centred on its mass centre) and the viewer's camera frame
(OpenCV: x right, y down, z forward), related by ``R_cam_obj`` (:func:`tree.dome.viewer_frame`).
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError
from tree.dome import viewer_frame
from vision.attitude import roll


@dataclass(frozen=True)
class Sensor:
    """The sensor a tree is compiled for.

    Attributes
    ----------
    light_dirs : (3, 3) tuple of float
        Row k: unit direction towards light k, camera frame.
    pixel : float
        Metres of surface per pixel at ``distance`` (the bench's camera at the bin).
    distance : float
        Metres from the camera to the part.
    albedo : float
        The part's albedo assumed for the brightness tests.
    min_radiance, max_incidence_deg : float
        The needle map's thresholds.
    min_face_pixels : int
        Detectable pixels for a face to count as detectable (the regions' ``min_area``).
    """

    light_dirs: tuple
    pixel: float
    distance: float = 0.85
    albedo: float = 0.6
    min_radiance: float = 0.08
    max_incidence_deg: float = 85.0
    min_face_pixels: int = 20

    def __post_init__(self):
        S = np.asarray(self.light_dirs, dtype=np.float64)
        if S.shape != (3, 3) or not np.allclose(np.linalg.norm(S, axis=1), 1.0, atol=1e-6):
            raise InputError(f"sensor light_dirs: {np.asarray(self.light_dirs).tolist()!r}; expected three unit vectors")
        if not (np.isfinite(self.pixel) and 1e-5 <= self.pixel <= 0.01):
            raise InputError(f"sensor pixel: {self.pixel!r} m; expected 1e-5 to 0.01 m")
        if not (np.isfinite(self.distance) and 0.05 <= self.distance <= 10):
            raise InputError(f"sensor distance: {self.distance!r} m; expected 0.05 to 10 m")
        object.__setattr__(self, "light_dirs", tuple(tuple(float(x) for x in row) for row in S))

    @property
    def focal(self):
        """Pixels: the focal length that gives ``pixel`` at ``distance``."""
        return self.distance / self.pixel

    @classmethod
    def from_rig(cls, rig_spec, preset="default", **kw):
        """The sensor of a :class:`scenes.recipe.RigSpec`: camera 0's light directions, and its
        pixel footprint on the bin floor at quality ``preset``."""
        from sim.rig import build_rig
        from vision.maps import light_directions

        cameras, lights = build_rig(rig_spec, preset)
        cam = cameras[0]
        height = float(cam.centre[2])
        return cls(tuple(map(tuple, light_directions(cam, lights))), height / float(cam.K[0, 0]), height, **kw)

    def to_dict(self):
        return {"light_dirs": [list(r) for r in self.light_dirs], "pixel": self.pixel, "distance": self.distance,
                "albedo": self.albedo,
                "min_radiance": self.min_radiance, "max_incidence_deg": self.max_incidence_deg,
                "min_face_pixels": self.min_face_pixels}


@dataclass(frozen=True, eq=False)
class View:
    """The part alone seen from one direction.

    Attributes
    ----------
    direction : (3,) float64
        Object frame, from the part to the viewer.
    R_cam_obj : (3, 3) float64
        The camera sits at ``distance * direction`` (object frame), looking at the origin.
    K : (3, 3) float64
        Pinhole intrinsics (OpenCV), principal point at the image centre.
    pixel : float
        Metres per pixel at the part's mass centre.
    face : (H, W) int32
        CAD face id of the surface seen at each pixel, -1 where none.
    normals : (H, W, 3) float32
        Unit normals, camera frame (0 where none).
    depth : (H, W) float32
        z-depth, metres, camera frame (NaN where none).
    lit : (3, H, W) bool
        Lit by each light.
    detectable : (H, W) bool
        Where photometric stereo determines the orientation: the binary map.
    """

    direction: np.ndarray
    R_cam_obj: np.ndarray
    K: np.ndarray
    pixel: float
    face: np.ndarray
    normals: np.ndarray
    depth: np.ndarray
    lit: np.ndarray
    detectable: np.ndarray

    def face_pixels(self, n_faces):
        """``(visible, detectable)``: ``(n_faces,) int64`` pixels of each face."""
        seen = self.face >= 0
        return (np.bincount(self.face[seen], minlength=n_faces),
                np.bincount(self.face[self.detectable], minlength=n_faces))


@dataclass(frozen=True, eq=False)
class ApparentShape:
    """The label of one viewer direction.

    Attributes
    ----------
    direction : (3,) float64
    label : (F,) bool
        ``X_i``: face i is detectable.
    visible_area, detectable_area : (F,) float64
        Square metres of each face's image (projected), seen and detectable.
    """

    direction: np.ndarray
    label: np.ndarray
    visible_area: np.ndarray
    detectable_area: np.ndarray

    @property
    def sectional_area(self):
        """Square metres of detectable image: the paper's sectional area."""
        return float(self.detectable_area.sum())


class Viewer:
    """Renders :class:`View` of one part for one :class:`Sensor` (the ray caster built once)."""

    def __init__(self, part, sensor):
        from sim.render import Material, RayCaster, shading_mesh, Surface

        self.part, self.sensor = part, sensor
        v, f, n = shading_mesh(part)
        self._caster = RayCaster([Surface(0, v, f, n, Material())])
        self._face_ids = np.asarray(part.face_ids, dtype=np.int32)
        self.radius = float(np.linalg.norm(np.asarray(part.mesh.vertices), axis=1).max())
        self.size = 2 * int(np.ceil(1.05 * self.radius / sensor.pixel)) + 1

    def view(self, direction, *, up=None, R_cam_obj=None):
        """:class:`View` from ``direction`` ((3,), object frame); the rotation about it from
        ``up`` (see :func:`tree.dome.viewer_frame`) or given as ``R_cam_obj``."""
        R = viewer_frame(direction, up=up) if R_cam_obj is None else np.asarray(R_cam_obj, dtype=np.float64)
        return self.views([R])[0]

    def views(self, rotations, *, batch=24):
        """:class:`View` for each R_cam_obj of ``rotations`` (the camera looks along its z at
        the part), ``batch`` views per ray cast."""
        out = []
        rotations = [np.asarray(R, dtype=np.float64) for R in rotations]
        for start in range(0, len(rotations), batch):
            out += self._views(rotations[start:start + batch])
        return out

    def _views(self, Rs):
        s = self.sensor
        N = self.size
        K = np.array([[s.focal, 0.0, (N - 1) / 2], [0.0, s.focal, (N - 1) / 2], [0.0, 0.0, 1.0]])
        uu, vv = np.meshgrid(np.arange(N, dtype=np.float64), np.arange(N, dtype=np.float64))
        rays_cam = np.stack([uu.ravel(), vv.ravel(), np.ones(N * N)], axis=1) @ np.linalg.inv(K).T  # z = 1
        S_cam = np.asarray(s.light_dirs)
        origins, dirs, lights = [], [], []
        for R in Rs:
            d = rays_cam @ R  # object frame
            dirs.append(d / np.linalg.norm(d, axis=1, keepdims=True))
            origins.append(np.broadcast_to(-s.distance * R[2], (N * N, 3)))
            lights.append(np.broadcast_to((S_cam @ R)[:, None, :], (3, N * N, 3)))  # object frame
        hit = self._caster.cast(np.concatenate(origins), np.concatenate(dirs), np.concatenate(lights, axis=1))
        z_per_t = 1.0 / np.linalg.norm(rays_cam, axis=1)
        cos_min = np.cos(np.radians(s.max_incidence_deg))
        out = []
        for i, R in enumerate(Rs):
            sl = slice(i * N * N, (i + 1) * N * N)
            valid = hit["valid"][sl]
            face = np.where(valid, self._face_ids[np.maximum(hit["prim"][sl], 0)], -1).astype(np.int32)
            n_cam = hit["n"][sl] @ R.T
            lit = hit["lit"][:, sl]
            cos_light = n_cam @ S_cam.T  # (N*N, 3)
            detectable = (valid & lit.all(axis=0) & (s.albedo * cos_light >= s.min_radiance).all(axis=1)
                          & (cos_light >= cos_min).all(axis=1) & (-n_cam[:, 2] >= cos_min))
            depth = np.where(valid, hit["t"][sl] * z_per_t, np.nan)
            out.append(View(-R[2], R, K, s.pixel, face.reshape(N, N),
                            np.where(valid[:, None], n_cam, 0).astype(np.float32).reshape(N, N, 3),
                            depth.astype(np.float32).reshape(N, N), lit.reshape(3, N, N), detectable.reshape(N, N)))
        return out

    def apparent_shape(self, view):
        """:class:`ApparentShape` of a :class:`View`."""
        F = len(self.part.faces)
        visible, detectable = view.face_pixels(F)
        px2 = view.pixel ** 2
        return ApparentShape(view.direction, detectable >= self.sensor.min_face_pixels, visible * px2,
                             detectable * px2)


ROLLS_DEG = (0.0, 40.0, 80.0)  # the three lights are 120 deg apart: these are all rotations apart


def apparent_shapes(part, sensor, directions, *, viewer=None, rolls_deg=ROLLS_DEG):
    """The :class:`ApparentShape` of ``part`` from each of ``directions`` ((N, 3), object frame).

    The lights turn with the viewer, so what is detectable depends on the rotation about the
    view too; a face's label bit is the majority over ``rolls_deg`` (rotations of the default
    :func:`tree.dome.viewer_frame`; with lights 120 deg apart, rotations 40 deg apart are
    distinct), and the areas are their means. The paper's viewer rotation does not change
    its labels; ours does, and this keeps the label from hanging on one arbitrary rotation.
    """
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    viewer = viewer or Viewer(part, sensor)
    rolls = [np.radians(r) for r in rolls_deg]
    Rs = [roll(a) @ viewer_frame(x) for x in d for a in rolls]
    shapes = [viewer.apparent_shape(v) for v in viewer.views(Rs)]
    out = []
    for i, x in enumerate(d):
        mine = shapes[i * len(rolls):(i + 1) * len(rolls)]
        votes = np.sum([s.label for s in mine], axis=0)
        out.append(ApparentShape(x / np.linalg.norm(x), votes * 2 > len(rolls),
                                 np.mean([s.visible_area for s in mine], axis=0),
                                 np.mean([s.detectable_area for s in mine], axis=0)))
    return tuple(out)
