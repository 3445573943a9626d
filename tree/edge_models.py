"""The edge work models of a representative attitude: the edge distribution of each of its
regions (:mod:`vision.edge_distribution`), from every direction of its range.

For each direction of the range, the part alone is seen under the three rotations about the
view that light it differently (:data:`tree.apparent.ROLLS_DEG`), shaded without noise
(:func:`tree.observe.synthetic_images`) and its edges found with the recognizer's
:func:`vision.edges.edge_map`. A region is the detectable pixels of the CAD faces that made the
work model's region at the representative attitude; its frame is its mass centre and mean
normal in that view and the image of the work model's axis (known here, since the pose is).
Kept: the edges found under at least two of the three rotations (a direction from which the
region is seen under fewer is left out), of those the ones a half turn about the region's
centre does not map onto edges (within two pixels, stretched by the face's foreshortening),
thinned to ``limit`` points.
"""

import numpy as np

from tree.apparent import ROLLS_DEG
from tree.dome import viewer_frame
from tree.observe import synthetic_images
from vision.attitude import lift_axis, roll
from vision.edge_distribution import EdgeModels, common_edges, edge_distribution, half_turn_edges, thin
from vision.edges import edge_map
from vision.features import mask_moments, mean_normal, region_pixel

EDGE_REACH = 1.5  # edges within this times the region's largest d(theta) of its mass centre
EDGE_LIMIT = 150  # points kept per direction


def _faces(ids, *, share=0.05):
    """The CAD face ids making at least ``share`` of a region's pixels (a few stray pixels of
    a neighbouring face do not make it part of the region)."""
    faces, counts = np.unique(ids, return_counts=True)
    return faces[counts >= share * counts.sum()]


def edge_models(viewer, model, rep_view, directions, *, rolls_deg=ROLLS_DEG, limit=EDGE_LIMIT):
    """``list`` of :class:`vision.edge_distribution.EdgeModels`, one per region of the work model.

    Parameters
    ----------
    viewer : tree.apparent.Viewer
    model : tree.observe.Observation
        The noise-free observation at the representative attitude.
    rep_view : tree.apparent.View
        Its view.
    directions : (J, 3) float
        The attitude's range, unit viewer directions in the object frame.
    """
    sensor = viewer.sensor
    R_rep = rep_view.R_cam_obj
    regions = [(_faces(rep_view.face[p.mask]), R_rep.T @ lift_axis(p.axis, p.mean_normal),
                EDGE_REACH * float(np.max(p.shape)), 2 * p.pixel / max(abs(p.mean_normal[2]), 0.3))
               for p in model.parts]
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    rolls = [np.radians(a) for a in rolls_deg]
    Rs = [roll(a) @ viewer_frame(d) for d in directions for a in rolls]
    per_view = []  # per view, per region: its EdgeDistribution (empty where the region is not seen)
    for R, view in zip(Rs, viewer.views(Rs)):
        em = edge_map(synthetic_images(view, sensor.light_dirs, albedo=sensor.albedo))
        row = []
        for faces, a_obj, reach, _ in regions:
            mask = view.detectable & np.isin(view.face, faces)
            if mask.sum() < sensor.min_face_pixels:
                row.append(None)
                continue
            pixel = region_pixel(mask, view.depth, view.K)
            n = mean_normal(view.normals[mask].astype(np.float64), pixel)
            a_cam = R @ a_obj
            row.append(edge_distribution(em.edges, em.direction, mask_moments(mask).centroid, n, pixel,
                                         float(np.arctan2(a_cam[1], a_cam[0])), reach=reach))
        per_view.append(row)
    out = []
    for k, (_, _, _, tolerance) in enumerate(regions):
        dirs, dists = [], []
        for j, d in enumerate(directions):
            seen = [per_view[j * len(rolls) + r][k] for r in range(len(rolls))]
            seen = [x for x in seen if x is not None]
            if not seen:
                continue
            if len(seen) < 2:  # an edge must be seen under two rotations at least
                continue
            kept = common_edges(seen, tolerance=tolerance, votes=2)
            dirs.append(d / np.linalg.norm(d))
            dists.append(thin(half_turn_edges(kept, tolerance=tolerance), limit))
        out.append(EdgeModels(np.array(dirs).reshape(-1, 3), tuple(dists)))
    return out
