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
from vision.features import canonical_axis, face_shape, mean_normal, region_description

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
class Observation:
    """What the recognizer computes from the maps of one view.

    Attributes
    ----------
    features : dict of str -> (k,) float64
        :func:`vision.features.region_description` of the largest region.
    mean_normal : (3,) float64
        The target region's EGI mass centre, camera frame.
    axis : float
        Its canonical axis (:func:`vision.features.canonical_axis`), radians in the image.
    regions : int
        Isolated regions of the part.
    shape : (72,) float64
        The target's face shape ``d(theta)`` from the image x axis, for the rotation rule.
    mask : (H, W) bool
        The target's pixels.
    """

    features: dict
    mean_normal: np.ndarray
    axis: float
    regions: int
    shape: np.ndarray
    mask: np.ndarray


def observe(view, egi_directions, *, noise=None, rng=None):
    """:class:`Observation` of a view, or None when no region is left to see."""
    normals, solved, depth = synthetic_maps(view, noise, rng)
    labels, regions = label_regions(solved, normals, depth=depth, K=view.K)
    if not regions:
        return None
    target = regions[0]
    features = region_description(labels, regions, target.label, normals, depth, view.K, egi_directions)
    mask = labels == target.label
    z = depth[mask & np.isfinite(depth)]
    pixel = (float(np.median(z)) if z.size else 1.0) / float(view.K[0, 0])
    n = mean_normal(normals[mask], pixel)
    return Observation(features, n, canonical_axis(mask, n, pixel), len(regions),
                       face_shape(mask, n, pixel, bins=SHAPE_BINS, reference=0.0), mask)
