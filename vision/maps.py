"""All input maps of one scene, from its images and calibration only (never ground truth).

Camera 0 is the reference: its needle map, binary map, regions and edge map, and the depth
map in its frame from the pair; camera 1's needle map is computed too (the paper's pair of
photometric-stereo systems).

Order: the stereo depth (images only), then camera 0's needle map twice: plain photometric
stereo, whose normals and the depth give the light the visible surfaces reflect onto each
other (:mod:`vision.interreflection`), then photometric stereo with that light taken out.
Camera 1 has no depth map of its own, so its needle map is the plain one.
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError
from vision.edges import edge_map
from vision.interreflection import irradiance_vectors
from vision.needle import photometric_stereo
from vision.regions import label_regions
from vision.stereo import stereo_depth


@dataclass(frozen=True, eq=False)
class Maps:
    """The maps of one scene.

    Attributes
    ----------
    needles : tuple of vision.needle.NeedleMap
        Per camera (normals in that camera's frame).
    labels : (H, W) int32
        Regions of camera 0's binary map (0: none).
    regions : tuple of vision.regions.Region
    edges : vision.edges.EdgeMap
        Camera 0.
    depth : (H, W) float32
        z in camera 0's frame, metres, NaN where unknown.
    """

    needles: tuple
    labels: np.ndarray
    regions: tuple
    edges: object
    depth: np.ndarray


def light_directions(camera, lights):
    """``(L, 3) float64``: each light's direction (towards it) in ``camera``'s frame."""
    for light in lights:
        if light.kind != "directional":
            raise InputError(f"light {light.name}: kind {light.kind!r}; photometric stereo here needs "
                             "directional (distant) lights")
    return np.array([camera.T_cam_world[:3, :3] @ light.direction for light in lights])


def depth_range(camera, bin_spec, *, margin=0.05):
    """Nearest and farthest z (metres) of the bin's inside seen from ``camera``, plus a margin."""
    lx, ly, h = bin_spec.inner_size
    corners = np.array([[sx * lx / 2, sy * ly / 2, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, h)])
    _, z = camera.project(corners)
    return float(z.min() - margin), float(z.max() + margin)


def compute_maps(images, cameras, lights, bin_spec, *, interreflection=True):
    """The maps of a scene.

    Parameters
    ----------
    images : (C, L, H, W) float
        Linear radiance, camera ``c`` under light ``l`` (C = 2, L = 3).
    cameras : sequence of sim.rig.Camera
    lights : sequence of sim.rig.Light
    bin_spec : scenes.recipe.BinSpec
        Where the bin is (calibration), to bound the stereo search.
    interreflection : bool
        Take the light reflected between visible surfaces out of camera 0's needle map
        (default); False gives plain photometric stereo, for comparison.

    Returns
    -------
    Maps
    """
    I = np.asarray(images)
    if I.ndim != 4 or I.shape[0] != len(cameras) or I.shape[1] != len(lights) or len(cameras) != 2:
        raise InputError(f"images: shape {I.shape}; expected (2, {len(lights)}, H, W) for 2 cameras and "
                         f"{len(lights)} lights")
    E = [light.irradiance for light in lights]
    S = [light_directions(cam, lights) for cam in cameras]
    plain = [photometric_stereo(I[c], S[c], E) for c in range(len(cameras))]
    depth = stereo_depth(I[0], I[1], cameras[0], cameras[1], z_range=depth_range(cameras[0], bin_spec))
    indirect = (irradiance_vectors(I[0], depth, plain[0].normals, plain[0].solved, cameras[0].K, light_dirs=S[0],
                                   irradiance=E, albedo=plain[0].albedo) if interreflection else None)
    needles = (photometric_stereo(I[0], S[0], E, indirect=indirect) if interreflection else plain[0], plain[1])
    labels, regions = label_regions(needles[0].solved, needles[0].normals, needles[0].albedo, depth=depth,
                                    K=cameras[0].K)
    edges = edge_map(I[0])
    return Maps(needles, labels, regions, edges, depth)
