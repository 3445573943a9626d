"""Export to the BOP layout (https://github.com/thodan/bop_toolkit/blob/master/docs/bop_datasets_format.md),
so that bop_toolkit and other people's methods run on our scenes, and our results on theirs.

Layout written (millimetres throughout, as BOP)::

    DATASET/
      binpick_bop.json            what was exported: the scenes, part names -> obj_id
      camera.json                 the cameras' intrinsics (all scenes share the rig)
      test_targets_bop19.json     [{scene_id, im_id, obj_id, inst_count}]: instances >= 10% visible
      models/obj_000001.ply       each part's mesh (object frame, mm; ASCII with vertex normals)
      models/models_info.json     {obj_id: diameter, min_x.., size_x.., symmetries_discrete
                                   (flattened 4x4, mm), symmetries_continuous ({axis, offset})}
      models_eval/                the same models (bop_toolkit evaluates on models_eval/)
      test/000001/                one BOP scene per binpick scene, in the order given
        gray/000000.png           image 0 = camera 0, image 1 = camera 1: the mean of the three
                                  lights' images, tone-mapped to 8 bits (the linear per-light
                                  radiance stays in the binpick scene folder)
        depth/000000.png          uint16 ground-truth z-depth, in units of depth_scale mm
        mask_visib/000000_000000.png   each instance's visible pixels, per image
        scene_camera.json         {im_id: cam_K, depth_scale, cam_R_w2c, cam_t_w2c (mm)}
        scene_gt.json             {im_id: [{cam_R_m2c, cam_t_m2c (mm), obj_id}]}
        scene_gt_info.json        {im_id: [{bbox_obj, bbox_visib, px_count_all,
                                   px_count_valid, px_count_visib, visib_fract}]}
      binpick_DATASET-test.csv    with poses: scene_id,im_id,obj_id,score,R,t,time (R row-major,
                                  t in mm, time in seconds per image, as BOP's results format)

A new export is built beside ``out`` and renamed into place; an earlier binpick export at
``out`` is replaced whole only once the new one is complete; any other existing folder is
refused.

To evaluate with bop_toolkit, register the dataset in its ``dataset_params.py`` (name the
folder, e.g. ``binpick``, with ``gray`` images and the ``test`` split) and point
``BOP_PATH`` at its parent. Known difference: ``visib_fract`` (and ``px_count_all``) counts
only the silhouette inside the image and takes visibility from the instance map, where BOP
renders an enlarged image and applies its 15 mm depth tolerance; they differ for parts cut
by the image border.
"""

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from scenes.errors import InputError

def encode_png(image):
    """PNG bytes of a single-channel ``(H, W)`` uint8 or uint16 image."""
    import cv2

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(image))
    if not ok:
        raise RuntimeError(f"PNG encoding failed for an image of shape {np.shape(image)}")
    return buf.tobytes()


DEPTH_SCALE = 0.1  # mm per depth PNG unit: 0.85 m is 8500
TARGET_VISIBLE = 0.1  # BOP19's targets: instances at least this visible
MARKER = "binpick_bop.json"


def _bbox(mask):
    """BOP's ``calc_2d_bbox`` of a mask: ``[x, y, max - min, max - min]``; -1s when empty."""
    v, u = np.nonzero(mask)
    if not len(u):
        return [-1, -1, -1, -1]
    return [int(u.min()), int(v.min()), int(u.max() - u.min()), int(v.max() - v.min())]


def models_info(part):
    """``dict``: BOP's ``models_info`` entry of a part (mm)."""
    v = np.asarray(part.mesh.vertices, dtype=np.float64) * 1e3
    lo, size = v.min(axis=0), v.max(axis=0) - v.min(axis=0)
    info = {"diameter": part.diameter * 1e3, "min_x": lo[0], "min_y": lo[1], "min_z": lo[2],
            "size_x": size[0], "size_y": size[1], "size_z": size[2]}
    sym = part.symmetry
    if sym.discrete:
        info["symmetries_discrete"] = [np.vstack([np.hstack([np.asarray(R), np.zeros((3, 1))]),
                                                  [0, 0, 0, 1]]).ravel().tolist() for R in sym.discrete]
    if sym.continuous:
        info["symmetries_continuous"] = [{"axis": np.asarray(a, dtype=np.float64).tolist(), "offset": [0.0, 0.0, 0.0]}
                                         for a in sym.continuous]
    return {k: (float(x) if isinstance(x, (float, np.floating)) else x) for k, x in info.items()}


def export_bop(scene_dirs, out, *, poses=(), name="binpick"):
    """Write the BOP dataset ``out`` of the binpick scene folders ``scene_dirs``; ``poses``:
    poses files (``binpick recognize``), each of one of the scenes, for the results CSV.
    Returns ``dict`` of what was written.

    Scene by scene: every scene is first loaded (so checked) and released, keeping its cameras
    and parts (the object ids need all the part names); then each is loaded again, written and
    released. One scene is in memory at a time (about 22 MB at ``default``), whatever their
    number; each is read twice."""
    from sim.scene_folder import load_scene
    from sim.score import load_poses, scene_digest

    out = Path(out)
    if out.exists() and not (out / MARKER).exists():
        if not out.is_dir() or any(out.iterdir()):
            raise InputError(f"--out {out}: exists and is not a binpick BOP export; expected a new folder or an "
                             "earlier export to replace")
    if not scene_dirs:
        raise InputError("scenes: none given; expected at least one scene folder")
    heads = [_head(d) for d in scene_dirs]  # (cameras, parts) of each scene
    digests = [scene_digest(d) for d in scene_dirs]
    docs = []
    for p in poses:
        try:
            doc = json.loads(Path(p).read_text(encoding="utf-8"))
            k = digests.index(doc.get("scene_sha256"))
        except (OSError, ValueError, AttributeError, json.JSONDecodeError):
            raise InputError(f"--poses {p}: not the poses of one of the scenes given; expected a poses file "
                             "written by binpick recognize from one of them") from None
        doc = load_poses(p, scene_dirs[k])
        names = [c.name for c in heads[k][0]]
        if doc.get("camera") not in names:
            raise InputError(f"--poses {p}: camera {doc.get('camera')!r}; expected one of {', '.join(names)}")
        docs.append((k, names.index(doc["camera"]), doc))
    parts = {}
    for d, (_, scene_parts) in zip(scene_dirs, heads):
        for n, part in scene_parts.items():
            if n in parts and parts[n].mesh_hash != part.mesh_hash:
                raise InputError(f"scene {d}: part {n!r} has another mesh than in an earlier scene; expected one "
                                 "mesh per part name across the scenes exported together")
            parts.setdefault(n, part)
    obj_id = {n: k + 1 for k, n in enumerate(sorted(parts))}
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        from trimesh.exchange.ply import export_ply

        info = {}
        for sub in ("models", "models_eval"):  # bop_toolkit evaluates on models_eval/
            (stage / sub).mkdir()
        for n, part in parts.items():
            mesh = part.mesh.copy()
            mesh.apply_scale(1e3)
            ply = export_ply(mesh, encoding="ascii", vertex_normal=True)
            for sub in ("models", "models_eval"):
                (stage / sub / f"obj_{obj_id[n]:06d}.ply").write_bytes(ply)
            info[str(obj_id[n])] = models_info(part)
        for sub in ("models", "models_eval"):
            (stage / sub / "models_info.json").write_text(json.dumps(info, indent=2))
        cam0 = heads[0][0][0]
        (stage / "camera.json").write_text(json.dumps({
            "cx": float(cam0.K[0, 2]), "cy": float(cam0.K[1, 2]), "fx": float(cam0.K[0, 0]), "fy": float(cam0.K[1, 1]),
            "width": cam0.width, "height": cam0.height, "depth_scale": DEPTH_SCALE}, indent=2))
        targets = []
        for k, d in enumerate(scene_dirs):
            # the scene is referenced by this call alone: released when it returns
            targets += _write_scene(stage / "test" / f"{k + 1:06d}", load_scene(d), k + 1, obj_id, parts)
        (stage / "test_targets_bop19.json").write_text(json.dumps(targets, indent=2))
        results = 0
        if docs:
            lines = ["scene_id,im_id,obj_id,score,R,t,time"]
            for k, im, doc in docs:
                seconds = float(doc.get("seconds", 0.0)) + float(doc.get("maps_seconds", 0.0))
                for d in doc["detections"]:
                    if d["part"] not in obj_id:
                        raise InputError(f"poses of scene {k + 1}: part {d['part']!r} is not among the scenes' parts")
                    T = np.asarray(d["T_cam_obj"], dtype=np.float64)
                    lines.append(f"{k + 1},{im},{obj_id[d['part']]},{float(d['score']):.6f},"
                                 f"{' '.join(f'{x:.9f}' for x in T[:3, :3].ravel())},"
                                 f"{' '.join(f'{x:.6f}' for x in T[:3, 3] * 1e3)},{seconds:.3f}")
                    results += 1
            (stage / f"{name}_{out.name}-test.csv").write_text("\n".join(lines) + "\n")
        summary = {"format": "bop", "scenes": [str(d) for d in scene_dirs], "scene_sha256": digests,
                   "obj_ids": obj_id, "depth_scale": DEPTH_SCALE, "results": results}
        (stage / MARKER).write_text(json.dumps(summary, indent=2))
        _swap_into_place(stage, out)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return summary


def _head(scene_dir):
    """``(cameras, parts)`` of a scene folder, loaded whole (and so checked) and released."""
    from sim.scene_folder import load_scene

    scene = load_scene(scene_dir)
    return scene.cameras, scene.parts()


def _write_scene(root, s, scene_id, obj_id, parts):
    """Write the scene ``s`` as the BOP scene folder ``root`` (``test/<scene_id>``); returns its
    BOP19 targets, ``[{scene_id, im_id, obj_id, inst_count}]``."""
    from sim.contact_sheet import exposure, tone_map

    for sub in ("gray", "depth", "mask_visib"):
        (root / sub).mkdir(parents=True)
    cams, gts, gt_info, targets = {}, {}, {}, []
    for c, cam in enumerate(s.cameras):
        T = cam.T_cam_world
        cams[str(c)] = {"cam_K": cam.K.ravel().tolist(), "depth_scale": DEPTH_SCALE,
                        "cam_R_w2c": T[:3, :3].ravel().tolist(), "cam_t_w2c": (T[:3, 3] * 1e3).tolist()}
        img = tone_map(s.images[c].mean(axis=0), exposure(s.images[c]))
        gray = img[..., 0]  # tone_map repeats the grey level in three channels
        (root / "gray" / f"{c:06d}.png").write_bytes(encode_png(gray))
        z = np.nan_to_num(s.truths[c].depth.astype(np.float64), nan=0.0) * 1e3 / DEPTH_SCALE
        depth_png = encode_png(np.clip(np.rint(z), 0, 65535).astype(np.uint16))
        (root / "depth" / f"{c:06d}.png").write_bytes(depth_png)
        rows, rinfo = [], []
        for j, inst in enumerate(s.instances):
            Tc = inst.T_cam_obj[c]
            rows.append({"cam_R_m2c": Tc[:3, :3].ravel().tolist(), "cam_t_m2c": (Tc[:3, 3] * 1e3).tolist(),
                         "obj_id": obj_id[inst.part]})
            visib = s.truths[c].instances == inst.id
            (root / "mask_visib" / f"{c:06d}_{j:06d}.png").write_bytes(encode_png(visib.astype(np.uint8) * 255))
            all_px = int(s.truths[c].silhouette_pixels[inst.id])
            rinfo.append({"bbox_obj": _bbox_of_projection(parts[inst.part], Tc, cam),
                          "bbox_visib": _bbox(visib),
                          "px_count_all": all_px, "px_count_valid": all_px, "px_count_visib": int(visib.sum()),
                          "visib_fract": float(inst.visible_fraction[c])})
        gts[str(c)], gt_info[str(c)] = rows, rinfo
        counts = {}
        for inst in s.instances:
            if inst.visible_fraction[c] >= TARGET_VISIBLE:
                counts[obj_id[inst.part]] = counts.get(obj_id[inst.part], 0) + 1
        targets += [{"scene_id": scene_id, "im_id": c, "obj_id": o, "inst_count": n}
                    for o, n in sorted(counts.items())]
    (root / "scene_camera.json").write_text(json.dumps(cams, indent=2))
    (root / "scene_gt.json").write_text(json.dumps(gts, indent=2))
    (root / "scene_gt_info.json").write_text(json.dumps(gt_info, indent=2))
    return targets


def _bbox_of_projection(part, T_cam_obj, cam):
    """The box of the part's whole silhouette, as BOP's ``bbox_obj`` (it may reach past the
    image): the box of its projected vertices, in pixels; -1s when it reaches behind the
    camera."""
    v = np.asarray(part.mesh.vertices) @ T_cam_obj[:3, :3].T + T_cam_obj[:3, 3]
    if (v[:, 2] <= 1e-6).any():
        return [-1, -1, -1, -1]
    uv = np.rint((v @ cam.K.T)[:, :2] / v[:, 2:3])
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    return [int(lo[0]), int(lo[1]), int(hi[0] - lo[0]), int(hi[1] - lo[1])]


def _swap_into_place(stage, out):
    """Rename the finished ``stage`` to ``out``; an earlier export there is moved aside first
    and removed only after the new one is in place."""
    old = None
    if out.exists():
        if out.is_dir() and not any(out.iterdir()):
            out.rmdir()
        else:
            old = out.parent / f".{out.name}.old-{os.getpid()}"
            os.rename(out, old)
    try:
        os.rename(stage, out)
    except OSError:
        if old is not None:
            os.rename(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
