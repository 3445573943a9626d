"""A quick preview picture of a settled pile, from pybullet's software renderer.

Not the bench's sensor (that is the Mitsuba renderer): a cheap look at the physics result,
a top view and an oblique view side by side.
"""

import numpy as np

from scenes.files import atomic_write_bytes


def look_at_matrices(eye, target, up, *, fov_deg, width, height, near=0.05, far=3.0):
    """pybullet view and projection matrices (column-major, 16 floats each)."""
    from sim.physics import _pybullet

    p = _pybullet()
    view = p.computeViewMatrix(list(eye), list(target), list(up))
    proj = p.computeProjectionMatrixFOV(fov_deg, width / height, near, far)
    return view, proj


def project_points(points_world, view, projection, width, height):
    """Pixel coordinates of world points under pybullet's view/projection matrices.

    Parameters
    ----------
    points_world : (N, 3) float, metres.
    view, projection : sequence of 16 float, column-major as pybullet returns them.
    width, height : int

    Returns
    -------
    uv : (N, 2) float64, pixels; u to the right, v down, origin at the top-left corner.
    """
    V = np.asarray(view, dtype=np.float64).reshape(4, 4).T
    P = np.asarray(projection, dtype=np.float64).reshape(4, 4).T
    ph = np.c_[np.asarray(points_world, dtype=np.float64), np.ones(len(points_world))]
    clip = ph @ (P @ V).T
    ndc = clip[:, :3] / clip[:, 3:4]
    return np.c_[(ndc[:, 0] + 1) * 0.5 * width, (1 - ndc[:, 1]) * 0.5 * height]


def preview_views(bin_spec, width=480, height=360):
    """The two preview cameras: ``[(name, view, projection)]``."""
    lx, ly, h = bin_spec.inner_size
    span = max(lx, ly)
    top = look_at_matrices((0, 0, 0.9), (0, 0, 0), (0, 1, 0), fov_deg=2 * np.rad2deg(np.arctan(0.62 * span / 0.9)),
                           width=width, height=height)
    oblique = look_at_matrices((0.0, -0.33, 0.68), (0, 0, 0.0), (0, 0, 1), fov_deg=40, width=width, height=height)
    return [("top", *top), ("oblique", *oblique)]


def render_preview(physics, bin_spec, *, width=480, height=360):
    """RGB picture ``(H, 2W, 3) uint8`` of the current world: top view | oblique view."""
    import cv2

    panels = []
    for name, view, proj in preview_views(bin_spec, width, height):
        rgb, _ = physics.camera_image(width, height, view, proj)
        img = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        cv2.putText(img, name, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (20, 20, 20), 1, cv2.LINE_AA)
        panels.append(img)
    return cv2.cvtColor(np.concatenate(panels, axis=1), cv2.COLOR_BGR2RGB)


def encode_png(rgb):
    """PNG bytes of an RGB ``(H, W, 3) uint8`` image."""
    import cv2

    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError(f"PNG encoding failed for an image of shape {np.shape(rgb)}")
    return buf.tobytes()


def write_png(path, rgb):
    """Write an RGB ``(H, W, 3) uint8`` image as PNG, atomically."""
    atomic_write_bytes(path, encode_png(rgb))
