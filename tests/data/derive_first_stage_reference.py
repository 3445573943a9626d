#!/usr/bin/env python3
"""Known answers for the verification's first stage (``DepthCheck.placed``) as the code of
2026-12-17 (commit 772919a) gave them one pose at a time, before the poses were checked in
batches (``DepthCheck.placed_many``): the batches must give each pose the same answer.

The scene is built here without the code under test: a 40 x 30 x 20 mm box seen 0.4 m
away, its depth and normals ray-cast by trimesh, depth missing on every 11th pixel, the
needle map solved but on a band of rows, the edge map the silhouette's outline and the
creases between faces. The poses cover the truth, slides, turns, a pose behind the camera,
one too far to fill 20 pixels, one half out of the image and some near the camera.

Run (against the one-pose-at-a-time code):
    git worktree add /tmp/old 772919a
    PYTHONPATH=/tmp/old python3 tests/data/derive_first_stage_reference.py
"""
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import trimesh

W, H = 320, 240
BOX = (0.040, 0.030, 0.020)


def _turn(axis, angle):
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def pose(dx=0.0, dy=0.0, turn=0.3, z=0.4):
    """The box turned ``turn`` rad about the view and tilted, its centre ``z`` from the camera."""
    T = np.eye(4)
    T[:3, :3] = _turn([0, 0, 1], turn) @ _turn([1, 0.3, 0], np.pi * 0.85)
    T[:3, 3] = [dx, dy, z + BOX[2] / 2]
    return T


def intrinsics():
    f = (W / 2) / np.tan(np.radians(40.0) / 2)
    return np.array([[f, 0, W / 2 - 0.5], [0, f, H / 2 - 0.5], [0, 0, 1.0]])


def scene():
    """``(model, maps, camera)`` for ``DepthCheck``: the box at :func:`pose` ``()``, ray-cast."""
    from scenes.part import surface_samples

    mesh = trimesh.creation.box(extents=BOX)
    truth = pose()
    seen = mesh.copy()
    seen.apply_transform(truth)
    K = intrinsics()
    v, u = np.mgrid[0:H, 0:W]
    rays = np.stack([u.ravel(), v.ravel(), np.ones(H * W)], axis=1) @ np.linalg.inv(K).T
    rays /= np.linalg.norm(rays, axis=1)[:, None]
    hits, ray, tri = trimesh.ray.ray_triangle.RayMeshIntersector(seen).intersects_location(
        np.zeros_like(rays), rays, multiple_hits=False)
    depth = np.full(H * W, np.nan)
    normals = np.zeros((H * W, 3))
    depth[ray] = hits[:, 2]
    normals[ray] = seen.face_normals[tri]
    face = np.full(H * W, -1)
    face[ray] = np.round(seen.face_normals[tri] @ [1.0, 10.0, 100.0], 3).astype(np.int64)  # which side
    solved = np.isfinite(depth)
    solved[(np.arange(H * W) // W) % 40 < 6] = False  # a band of rows without a needle
    depth[::11] = np.nan
    face = face.reshape(H, W)
    edges = np.zeros((H, W), dtype=bool)
    edges[:, 1:] |= face[:, 1:] != face[:, :-1]
    edges[1:, :] |= face[1:, :] != face[:-1, :]
    points, point_normals = surface_samples(mesh, 40000, seed=1)
    model = SimpleNamespace(dense_points=points, dense_normals=point_normals)
    maps = SimpleNamespace(depth=depth.reshape(H, W),
                           needles=[SimpleNamespace(normals=normals.reshape(H, W, 3), solved=solved.reshape(H, W))],
                           edges=SimpleNamespace(edges=edges))
    return model, maps, SimpleNamespace(K=K), np.flatnonzero(np.isfinite(depth))


def poses():
    out = [pose(dx, dy, turn) for dx in (-0.015, 0.0, 0.012) for dy in (-0.01, 0.006) for turn in (0.3, 0.9, 2.0, 3.4)]
    out.insert(3, np.array([[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -0.5], [0, 0, 0, 1]]))  # behind the camera
    out.insert(7, pose(z=30.0))  # too far: under 20 pixels
    out.insert(11, pose(0.17, 0.0))  # half out of the image
    out += [pose(0.0, 0.0, 0.3 + k, z=0.08) for k in range(4)]  # near: large windows
    return out


def main():
    from vision.depth_check import DepthCheck

    model, maps, camera, region = scene()
    ps = poses()
    out = {}
    for name, m in (("edges", maps), ("no_edges", SimpleNamespace(**{**vars(maps), "edges": None}))):
        check = DepthCheck(model, m, camera)
        half = check.half_pixels(region)
        out[name] = [{"moved": check.placed(T, half)[0].tolist(), "support": check.placed(T, half)[1],
                      "score": check.placed(T, half)[2]} for T in ps]
    path = Path(__file__).with_name("first_stage_reference.json")
    path.write_text(json.dumps({"poses": [T.tolist() for T in ps], **out}, indent=1) + "\n")
    print(f"wrote {path}: {len(ps)} poses")


if __name__ == "__main__":
    main()
