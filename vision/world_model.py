"""The world model around a detection, for grasping (the paper's "Applying the interpretation
tree": neighbouring regions modelled as dodecagonal prisms): :func:`obstacles`, used by
:func:`vision.recognize.recognize` and read by the vision policy's collision check; and
:func:`silhouette`, the pixels a part at a believed pose covers in a camera's image."""

import numpy as np

from scenes.errors import InputError
from vision.verify import explained

OWN_SHARE = 0.5  # a region around a detection this much of whose points its own surface explains is the part itself


def obstacles(detection, regions, candidates, diameter, *, sides=12, surface=None):
    """The world model around ``detection``: each region of ``candidates`` within the part's
    ``diameter`` of it that it does not explain, as a prism with a ``sides``-gon footprint (the
    paper's dodecagonal prism: :func:`_dodecagon`) enclosing the region's points seen from above,
    from the bin floor (z = 0) to their top (the 95th percentile of their heights: the stereo
    depth has outliers), world frame, metres.

    A region is the detection's own when it is one of ``detection.regions`` (the target and
    the brothers it took), or, given the part's ``surface`` (object-frame sample points and
    normals, ``vision.recognize.Model.points`` and ``.normals``), when at least
    :data:`OWN_SHARE` of its points lie on that surface at the detection's pose
    (``vision.verify.explained``): another face of the part, cut off by a shadow or an edge,
    that no brother test took. A prism there would stand on the part and block the grasps
    around it."""
    if int(sides) < 3:
        raise InputError(f"obstacles: sides={sides!r}; expected at least 3")
    T = regions.camera.T_world_cam
    centre = (T @ detection.T_cam_obj)[:3, 3]
    out = []
    for k in candidates:
        if k in detection.regions:
            continue
        p = regions.points(k, limit=500)
        if not len(p):
            continue
        w = p @ T[:3, :3].T + T[:3, 3]
        if np.linalg.norm(w.mean(axis=0)[:2] - centre[:2]) > diameter:
            continue
        if surface is not None and explained(detection.T_cam_obj, p, *surface) >= OWN_SHARE:
            continue
        out.append({"region": int(k), "footprint_xy": _dodecagon(w[:, :2], sides).tolist(), "z_min": 0.0,
                    "z_max": float(np.percentile(w[:, 2], 95))})
    return out


def _dodecagon(xy, sides=12):
    """``(sides, 2)``: the corners, in order, of the tightest polygon around the points ``xy``
    whose sides face ``sides`` directions evenly spaced: each side on the points' supporting
    line in its direction, each corner where two neighbouring sides meet. An elongated region
    (a tube lying across) keeps its shape; a regular polygon around it was as wide as it was
    long."""
    angles = np.arange(sides) * 2 * np.pi / sides
    u = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    h = (np.asarray(xy, dtype=np.float64) @ u.T).max(axis=0)
    nxt = np.roll(np.arange(sides), -1)
    return np.linalg.solve(np.stack([u, u[nxt]], axis=1), np.stack([h, h[nxt]], axis=1)[..., None])[..., 0]


def silhouette(mesh, T_world_obj, camera):
    """``(H, W) uint8``: 1 on the pixels of ``camera`` (sim.rig.Camera) that ``mesh`` (the part's,
    trimesh) covers at ``T_world_obj``, its triangles filled as projected."""
    import cv2

    v = np.asarray(mesh.vertices) @ np.asarray(T_world_obj)[:3, :3].T + np.asarray(T_world_obj)[:3, 3]
    uv, _ = camera.project(v)
    mask = np.zeros((camera.height, camera.width), dtype=np.uint8)
    for tri in np.round(uv[np.asarray(mesh.faces)]).astype(np.int32):  # one at a time: several polygons in
        cv2.fillPoly(mask, [tri], 1)  # one call fill by the even-odd rule, and a closed mesh covers its pixels twice
    return mask
