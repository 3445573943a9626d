"""Synthetic observations: the maps the recognizer would see of the part alone, noise-free and
with the bench's noise, and the features the recognizer computes from them.

A view (:class:`tree.apparent.View`) gives the true needle map, binary map and depth map of
the part alone. :func:`synthetic_maps` adds the bench's noise, :func:`observe` labels the
regions with :func:`vision.regions.label_regions` and describes the largest one with
:func:`vision.features.region_description`, exactly as the recognizer will on a scene.

The noise (:class:`Noise`) is modelled on ``benchmarks/results/maps.md`` at the default rig:
needle error about 2.2 deg median (interreflection bias, correlated over a face, plus
per-pixel noise) and stereo depth 1.4 mm median.

Given the sensor, an observation holds the edge map too: :func:`synthetic_images` shades the
view under each light (Lambertian, the view's cast shadows, relative image noise) and
:func:`vision.edges.edge_map` finds the edges, as it does in a scene's images.
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError
from vision.edges import edge_map
from vision.features import region_description
from vision.interpretation import region_view
from vision.regions import label_regions


@dataclass(frozen=True)
class Noise:
    """Noise of the synthetic maps.

    Attributes
    ----------
    normal_deg : float
        Per-pixel angular noise of the needle map (standard deviation of the tilt), degrees.
    bias_deg : float
        One random tilt per face seen (the interreflection bias), degrees.
    depth_m : float
        Per-pixel depth noise, metres.
    image : float
        Per-pixel relative noise of the synthetic images (the renders' Monte Carlo noise is
        about 0.7% at ``default`` quality).
    """

    normal_deg: float = 1.0
    bias_deg: float = 1.5
    depth_m: float = 0.0015
    image: float = 0.01

    def to_dict(self):
        return {"normal_deg": self.normal_deg, "bias_deg": self.bias_deg, "depth_m": self.depth_m,
                "image": self.image}


def _tilt(normals, e):
    """Unit normals ((N, 3)) turned by the small rotation vectors ``e`` ((N, 3) or (3,), radians)."""
    out = normals + np.cross(np.broadcast_to(e, normals.shape), normals)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def synthetic_maps(view, noise=None, rng=None):
    """``(normals (H, W, 3) float32, solved (H, W) bool, depth (H, W) float32)`` of a view, with
    ``noise`` (a :class:`Noise`, drawn from ``rng``) or without (None)."""
    solved = view.detectable.copy()
    normals = np.where(solved[..., None], view.normals, 0.0).astype(np.float64)
    depth = np.where(solved, view.depth, np.nan).astype(np.float64)
    if noise is not None:
        if rng is None:
            raise InputError("rng: missing; noisy maps need a seeded numpy Generator")
        for f in np.unique(view.face[solved]):  # one bias per face: the same turn for all its pixels
            sel = solved & (view.face == f)
            normals[sel] = _tilt(normals[sel], rng.normal(0.0, np.radians(noise.bias_deg) / np.sqrt(2), size=3))
        count = int(solved.sum())
        normals[solved] = _tilt(normals[solved], rng.normal(0.0, np.radians(noise.normal_deg) / np.sqrt(2),
                                                            size=(count, 3)))
        depth[solved] += rng.normal(0.0, noise.depth_m, size=count)
    return normals.astype(np.float32), solved, depth.astype(np.float32)


AMBIENT = 0.03  # light reaching every surface (interreflection), as a fraction of a face lit head-on


def synthetic_images(view, light_dirs, *, albedo=0.6, noise=None, rng=None):
    """``(3, H, W) float32``: linear images of a view, one per light (rows of ``light_dirs``
    (3, 3), unit, camera frame, towards the light): Lambertian, shadowed where the view is not
    lit, with a little ambient light on every surface and ``noise.image`` relative noise."""
    S = np.asarray(light_dirs, dtype=np.float64)
    n = view.normals.astype(np.float64)
    seen = view.face >= 0
    cos = np.clip(np.moveaxis(n @ S.T, -1, 0), 0.0, None)
    images = albedo * (cos * view.lit + AMBIENT) * seen
    if noise is not None and noise.image > 0:
        if rng is None:
            raise InputError("rng: missing; noisy images need a seeded numpy Generator")
        images = images * (1.0 + rng.normal(0.0, noise.image, size=images.shape))
    return np.clip(images, 0.0, None).astype(np.float32)


@dataclass(frozen=True, eq=False)
class Observation:
    """What the recognizer computes from the maps of one view.

    Attributes
    ----------
    features : dict of str -> (k,) float64
        :func:`vision.features.region_description` of the largest region (the target).
    parts : tuple of vision.interpretation.RegionView
        The largest regions (at most four), the target first.
    regions : int
        Isolated regions of the part, all of them.
    edge_pixels : (M, 2) int32 or None
        ``(u, v)`` of the edge map's pixels (None: observed without the sensor's lights).
    edge_directions : (M,) float32 or None
        Their gradient directions (:class:`vision.edges.EdgeMap`), radians.
    shape : (2,) int
        ``(H, W)`` of the maps.
    """

    features: dict
    parts: tuple
    regions: int
    edge_pixels: np.ndarray = None
    edge_directions: np.ndarray = None
    shape: tuple = (0, 0)

    def edges(self):
        """``(edges (H, W) bool, direction (H, W) float32)``: the edge map, dense."""
        if self.edge_pixels is None:
            raise InputError("observation: made without the sensor's lights, so it has no edge map")
        e = np.zeros(self.shape, dtype=bool)
        d = np.zeros(self.shape, dtype=np.float32)
        e[self.edge_pixels[:, 1], self.edge_pixels[:, 0]] = True
        d[self.edge_pixels[:, 1], self.edge_pixels[:, 0]] = self.edge_directions
        return e, d

    @property
    def target(self):
        return self.parts[0]


def observe(view, egi_directions, *, noise=None, rng=None, sensor=None):
    """:class:`Observation` of a view, or None when no region is left to see; with the edge
    map of its :func:`synthetic_images` when ``sensor`` (:class:`tree.apparent.Sensor`) is given."""
    normals, solved, depth = synthetic_maps(view, noise, rng)
    labels, regions = label_regions(solved, normals, depth=depth, K=view.K)
    if not regions:
        return None
    features = region_description(labels, regions, regions[0].label, normals, depth, view.K, egi_directions)
    parts = tuple(region_view(labels, r.label, normals, depth, view.K) for r in regions[:4])
    if sensor is None:
        return Observation(features, parts, len(regions), shape=solved.shape)
    em = edge_map(synthetic_images(view, sensor.light_dirs, albedo=sensor.albedo, noise=noise, rng=rng))
    v, u = np.nonzero(em.edges)
    return Observation(features, parts, len(regions), np.stack([u, v], axis=1).astype(np.int32),
                       em.direction[v, u], solved.shape)
