"""The point-pair-feature baseline on a scene: what a user would run instead of the tree.

``ppf_poses(scene, part)`` gives a poses document (as ``binpick recognize`` writes, without
regions or traces) from OpenCV contrib's PPF matcher (``benchmarks/ppf_worker.py``, run in its
own environment ``.venv-ppf``) on the same stereo depth map the recognizer uses, with the
bin's floor and walls cut away by the calibration, as a user of a plain point-cloud matcher
would. Detections are the matcher's best poses after its ICP, thinned so that no two lie
within 0.3 diameter, scored by their votes.
"""

import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
WORKER = Path(__file__).resolve().parent / "ppf_worker.py"
DEFAULT_VENV = ROOT / ".venv-ppf"
INSTALL = f"python3 -m venv {DEFAULT_VENV} && {DEFAULT_VENV}/bin/pip install -r benchmarks/requirements-ppf.txt"
SETTINGS = {"relative_sampling": 0.07, "relative_distance": 0.05, "scene_sampling": 0.025, "results": 60,
            "icp_iterations": 30}  # 1/40 of the scene as reference points, as OpenCV's sample; training at
# 0.05 of the diameter took 62 s for holed_block here, at 0.07 a quarter of that
BIN_CUT_M = 0.004  # points this close to the floor or a wall, or outside the bin, are cut


def ppf_python():
    """``.venv-ppf/bin/python`` when it exists, else None."""
    p = DEFAULT_VENV / "bin" / "python"
    return str(p) if p.exists() else None


def scene_points(depth, camera, bin_spec, *, step=2):
    """``(N, 3)`` camera-frame points (metres) of the stereo depth map, every ``step`` pixels,
    without the bin (module docstring)."""
    from vision.interpretation import region_points

    lx, ly, _ = bin_spec.inner_size
    grid = np.zeros(depth.shape, dtype=bool)
    grid[::step, ::step] = True
    p = region_points(grid, depth, camera.K)
    T = camera.T_world_cam
    w = p @ T[:3, :3].T + T[:3, 3]
    keep = ((w[:, 2] > BIN_CUT_M) & (np.abs(w[:, 0]) < lx / 2 - BIN_CUT_M) & (np.abs(w[:, 1]) < ly / 2 - BIN_CUT_M))
    return p[keep]


def ppf_poses(scene, part, depth, *, python=None, timeout=600):
    """``(detections, seconds)``: the baseline's detections (dicts with ``part``, ``T_cam_obj``,
    ``score``) on ``scene``'s camera 0 from the stereo ``depth`` map, and its wall time."""
    from scenes.part import surface_samples

    python = python or ppf_python()
    if python is None:
        raise RuntimeError(f"the PPF baseline needs its own environment; install it with: {INSTALL}")
    cam = scene.cameras[0]
    pts, nrm = surface_samples(part.mesh, 6000)
    model = np.hstack([pts * 1e3, nrm]).astype(np.float32)
    cloud = (scene_points(depth, cam, scene.recipe.bin) * 1e3).astype(np.float32)
    with tempfile.TemporaryDirectory(prefix="binpick-ppf-") as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, model=model, scene=cloud, **SETTINGS)
        t0 = time.perf_counter()
        proc = subprocess.run([python, "-I", str(WORKER), str(src), str(dst)], capture_output=True, text=True,
                              timeout=timeout)
        seconds = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(f"the PPF worker failed: {proc.stderr.strip().splitlines()[-1:]}")
        out = np.load(dst)
        poses, votes = out["poses"], out["votes"]
    diameter = float(np.linalg.norm(part.mesh.extents))
    kept = []
    for T, n in zip(poses, votes):
        T = T.copy()
        T[:3, 3] *= 1e-3
        if any(np.linalg.norm(T[:3, 3] - k["T"][:3, 3]) < 0.3 * diameter for k in kept):
            continue
        kept.append({"T": T, "votes": int(n)})
    top = max((k["votes"] for k in kept), default=1)
    return [{"part": part.name, "T_cam_obj": k["T"].tolist(), "score": k["votes"] / top} for k in kept], seconds
