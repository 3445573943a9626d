"""The point-pair-feature baseline (Drost et al. 2010, OpenCV contrib's ``ppf_match_3d``): the
worker of ``benchmarks/ppf.py``.

Runs inside a separate virtual environment with ``opencv-contrib-python-headless`` (which
must never share an environment with the project's ``opencv-python-headless``: both provide
``cv2``); it imports only ``cv2``, ``numpy`` and the standard library. Usage::

    python ppf_worker.py IN.npz OUT.npz

Install::

    python3 -m venv .venv-ppf        # in the repository root (git ignores it)
    .venv-ppf/bin/pip install -r benchmarks/requirements-ppf.txt

IN.npz: ``model`` (M, 6) float32 points and unit normals of the CAD surface, object frame,
millimetres; ``scene`` (S, 3) float32 points, camera frame, millimetres (the stereo depth,
the bin already removed); ``relative_sampling``, ``relative_distance`` (PPF3DDetector's step
sizes as fractions of the model's diameter), ``scene_sampling`` (the fraction of the scene
points used as reference points), ``results`` (how many poses to keep), ``icp_iterations``.

OUT.npz: ``poses`` (N, 4, 4) float64 object-to-camera transforms, millimetres, best first;
``votes`` (N,) int; ``residual`` (N,) float (ICP's); ``train_seconds``, ``match_seconds``.
"""

import sys
import time

import numpy as np


def main(src, dst):
    import cv2

    d = np.load(src)
    model = np.ascontiguousarray(d["model"], dtype=np.float32)
    scene = np.ascontiguousarray(d["scene"], dtype=np.float32)
    t0 = time.perf_counter()
    detector = cv2.ppf_match_3d_PPF3DDetector(float(d["relative_sampling"]), float(d["relative_distance"]))
    detector.trainModel(model)
    t1 = time.perf_counter()
    # the scene's normals, turned towards the camera at the origin
    scene_n = cv2.ppf_match_3d.computeNormalsPC3d(scene, 10, True, (0.0, 0.0, 0.0))[1]
    results = detector.match(np.ascontiguousarray(scene_n, dtype=np.float32), float(d["scene_sampling"]),
                             float(d["relative_distance"]))
    keep = results[:int(d["results"])]
    if keep and int(d["icp_iterations"]) > 0:
        icp = cv2.ppf_match_3d_ICP(int(d["icp_iterations"]), 0.005, 2.5, 8)
        _, keep = icp.registerModelToScene(model, np.ascontiguousarray(scene_n, dtype=np.float32), keep)
    t2 = time.perf_counter()
    poses = np.array([np.asarray(r.pose, dtype=np.float64) for r in keep]).reshape(-1, 4, 4)
    np.savez(dst, poses=poses, votes=np.array([int(r.numVotes) for r in keep], dtype=np.int64),
             residual=np.array([float(r.residual) for r in keep], dtype=np.float64),
             train_seconds=t1 - t0, match_seconds=t2 - t1)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
