"""Synthetic observations: the maps the recognizer would see of the part alone, noise-free and
with the bench's noise, and the features the recognizer computes from them.

A view (:class:`tree.apparent.View`) gives the true needle map, binary map and depth map of
the part alone. :func:`synthetic_maps` adds the bench's noise, :func:`observe` labels the
regions with :func:`vision.regions.label_regions` and describes the largest one with
:func:`vision.features.region_description`, exactly as the recognizer will on a scene.

The noise (:class:`Noise`) is modelled on ``benchmarks/results/maps.md`` at the default rig:
needle error about 2.2 deg median (interreflection bias, correlated over a face, plus
per-pixel noise) and stereo depth 1.4 mm median.
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError
from vision.features import (axis_skew, canonical_axis, face_inertia, face_shape, mean_normal, region_description,
                             region_pixel, shape_coverage)

SHAPE_BINS = 72  # the rotation rule's face shape: 5 deg bins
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
    """

    normal_deg: float = 1.0
    bias_deg: float = 1.5
    depth_m: float = 0.0015

    def to_dict(self):
        return {"normal_deg": self.normal_deg, "bias_deg": self.bias_deg, "depth_m": self.depth_m}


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


@dataclass(frozen=True, eq=False)
class RegionView:
    """One region of an observation, as the direction and rotation rules use it.

    Attributes
    ----------
    inertia : (2,) float64
        ``[sqrt(area) m, elongation]`` of its original face inertia.
    mean_normal : (3,) float64
        EGI mass centre, camera frame.
    axis : float
        Canonical axis (:func:`vision.features.canonical_axis`), radians in the image.
    shape : (72,) float64
        Face shape ``d(theta)`` from the image x axis.
    coverage : float
        The fraction of ``shape``'s bins with a boundary point (:func:`vision.features.shape_coverage`).
    skew : float
        Skewness of its area along ``axis`` (:func:`vision.features.axis_skew`).
    mask : (H, W) bool
        Its pixels.
    """

    inertia: np.ndarray
    mean_normal: np.ndarray
    axis: float
    shape: np.ndarray
    coverage: float
    skew: float
    mask: np.ndarray


@dataclass(frozen=True, eq=False)
class Observation:
    """What the recognizer computes from the maps of one view.

    Attributes
    ----------
    features : dict of str -> (k,) float64
        :func:`vision.features.region_description` of the largest region (the target).
    parts : tuple of RegionView
        The largest regions (at most four), the target first.
    regions : int
        Isolated regions of the part, all of them.
    """

    features: dict
    parts: tuple
    regions: int

    @property
    def target(self):
        return self.parts[0]


def _region_view(labels, label, normals, depth, K):
    mask = labels == label
    pixel = region_pixel(mask, depth, K)
    n = mean_normal(normals[mask], pixel)
    fi = face_inertia(mask, n, pixel)
    axis = canonical_axis(mask, n, pixel)
    return RegionView(np.array([np.sqrt(fi.area), fi.elongation]), n, axis,
                      face_shape(mask, n, pixel, bins=SHAPE_BINS, reference=0.0),
                      shape_coverage(mask, n, pixel, bins=SHAPE_BINS, reference=0.0), axis_skew(mask, n, axis), mask)


def observe(view, egi_directions, *, noise=None, rng=None):
    """:class:`Observation` of a view, or None when no region is left to see."""
    normals, solved, depth = synthetic_maps(view, noise, rng)
    labels, regions = label_regions(solved, normals, depth=depth, K=view.K)
    if not regions:
        return None
    features = region_description(labels, regions, regions[0].label, normals, depth, view.K, egi_directions)
    return Observation(features, tuple(_region_view(labels, r.label, normals, depth, view.K) for r in regions[:4]),
                       len(regions))
