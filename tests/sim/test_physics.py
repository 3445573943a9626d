"""Ground-truth poses are in the mesh frame: checked against pybullet's own pixels."""

import cv2
import numpy as np
import pytest

from scenes.library import load_part
from scenes.recipe import BinSpec, PhysicsSettings
from scenes.transforms import make_transform, random_rotation
from sim.physics import Physics
from sim.preview import look_at_matrices, project_points

W, H = 640, 480


def silhouette(part, T_world_obj, view, proj):
    """Our own rasterisation of the mesh placed by T_world_obj."""
    verts = (part.mesh.vertices @ T_world_obj[:3, :3].T) + T_world_obj[:3, 3]
    uv = project_points(verts, view, proj, W, H) - 0.5  # cv2 puts integer coordinates at pixel centres
    mask = np.zeros((H, W), np.uint8)
    for tri in part.mesh.faces:
        cv2.fillConvexPoly(mask, np.round(uv[tri] * 16).astype(np.int32), 1, lineType=cv2.LINE_8, shift=4)
    return mask.astype(bool)


@pytest.mark.parametrize("name", ["holed_block", "l_bracket"])
@pytest.mark.parametrize("seed", [0, 1])
def test_part_projects_onto_its_own_segmentation_pixels(name, seed):
    part = load_part(name)
    R = random_rotation(np.random.default_rng(seed))
    T_world_obj = make_transform(R, [0.01, -0.005, 0.06])
    view, proj = look_at_matrices((0.05, 0.03, 0.40), (0, 0, 0.05), (0, 1, 0), fov_deg=30, width=W, height=H)
    with Physics(PhysicsSettings()) as physics:
        physics.add_bin(BinSpec())
        body = physics.add_part(part, T_world_obj)
        np.testing.assert_allclose(physics.pose(body), T_world_obj, atol=1e-6)
        _, seg = physics.camera_image(W, H, view, proj)
    ours = silhouette(part, T_world_obj, view, proj)
    theirs = seg == body
    iou = (ours & theirs).sum() / (ours | theirs).sum()
    assert theirs.sum() > 2000
    assert iou > 0.95
    c_ours = np.argwhere(ours).mean(axis=0)
    c_theirs = np.argwhere(theirs).mean(axis=0)
    # TinyRenderer's rows sit about one pixel off the GL projection (measured 0.5-1.0 px in v,
    # < 0.1 px in u); a frame error of a millimetre is 4 px here
    assert np.linalg.norm(c_ours - c_theirs) < 1.5

    # negative control: taking pybullet's base pose as the mesh pose (the inertial-frame
    # trap) misses the pixels
    with Physics(PhysicsSettings()) as physics:
        body = physics.add_part(part, T_world_obj)
        pos, orn = physics._p.getBasePositionAndOrientation(body, physicsClientId=physics.client_id)
    from scenes.transforms import quat_to_matrix

    wrong = silhouette(part, make_transform(quat_to_matrix(orn), pos), view, proj)
    assert (wrong ^ theirs).sum() > 2 * (ours ^ theirs).sum()


def test_inertia_is_trimesh_principal_inertia():
    """The body frame is the principal frame, so the diagonal given to pybullet is exact."""
    part = load_part("holed_block")
    moments, T_obj_principal = part.principal
    R = T_obj_principal[:3, :3]
    np.testing.assert_allclose(R @ np.diag(moments) @ R.T, part.inertia, atol=1e-12)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_close_is_idempotent():
    physics = Physics(PhysicsSettings())
    physics.close()
    physics.close()
