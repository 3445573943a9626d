"""The README's picking picture: the vision policy's first picks from a bin, step by step.

Usage::

    python benchmarks/picking_figure.py [--part holed_block] [--count 20] [--steps 3] [--seed 0] \\
        [--quality fast] [--out docs/picking-vision.png]

Per pick one row: camera 0's image under light 0 as the policy saw it, the recognised target's
silhouette at its recognised pose (green) and the planned suction point with its approach
(red), titled with the outcome; then pybullet's top view of the pile after the pick.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None):
    import cv2

    from binpick.picking import make_env
    from scenes.recipe import BinSpec, PartCount, SceneRecipe
    from sim.contact_sheet import exposure, label, tone_map
    from sim.preview import write_png
    from sim.task import observation_from_images
    from vision.policy import VisionPolicy
    from vision.world_model import silhouette

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", default="holed_block")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quality", default="fast")
    ap.add_argument("--out", default=str(ROOT / "docs" / "picking-vision.png"))
    args = ap.parse_args(argv)
    recipe = SceneRecipe(parts=(PartCount(args.part, args.count),), bin=BinSpec(inner_size=(0.30, 0.20, 0.08)))
    env = make_env(recipe, "suction", "images", args.quality, render_mode="rgb_array")
    policy = VisionPolicy(env)
    part = env.unwrapped.parts[args.part]
    obs, info = env.reset(seed=args.seed)
    rows = []
    for k in range(args.steps):
        cameras, _ = observation_from_images(obs, recipe)
        cam = cameras[0]
        image = tone_map(obs["images"][0, 0], exposure([obs["images"][0]]))
        action = policy(obs, info)
        pick = env.unwrapped.coding.decode(action)
        target = policy.last["target"]
        if target is not None:
            contours, _ = cv2.findContours(silhouette(part.mesh, target["T_world_obj"], cam), cv2.RETR_EXTERNAL,
                                           cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(image, contours, -1, (60, 220, 60), 1, cv2.LINE_AA)
        (u0, v0), (u1, v1) = cam.project(np.stack([pick.point - 0.04 * pick.approach, pick.point]))[0]
        cv2.arrowedLine(image, (int(u0), int(v0)), (int(u1), int(v1)), (230, 40, 40), 2, cv2.LINE_AA, tipLength=0.3)
        obs, reward, terminated, truncated, info = env.step(action)
        how = {"model": "planned on the recognised pose", "maps": "from the maps alone",
               "model, unconfirmed": "on the recognised pose, not borne out by the maps"}.get(
                   policy.last.get("source"), "blind: nothing found")
        left = label(image, f"pick {k + 1}: {info['reason']} ({how})")
        view = env.render()
        top = view[:, : view.shape[1] // 2]
        top = cv2.resize(top, (int(top.shape[1] * left.shape[0] / top.shape[0]), left.shape[0]))
        rows.append(np.concatenate([left, label(top, f"after pick {k + 1}: {info['remaining']} left")], axis=1))
        if terminated or truncated:
            break
    write_png(args.out, np.concatenate(rows, axis=0))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
