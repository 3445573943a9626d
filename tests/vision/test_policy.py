"""The vision policy end to end: one holed block lying on its largest face in the tray, seen by
the sensor, recognised with its tree and picked by suction at a planned grasp."""

import gymnasium as gym
import numpy as np
import pytest

from scenes.errors import InputError
from scenes.recipe import RigSpec, SceneRecipe
from scenes.transforms import axis_angle_matrix, make_transform
from sim.registration import register
from sim.rig import Quality
from tree.apparent import Sensor
from tree.compile import compile_tree
from vision.policy import VisionPolicy

register()  # the env ids, as `import binpick` does

TRAY = {"version": 1, "parts": [{"part": "holed_block", "count": 1}], "seed": 7,
        "bin": {"inner_size": [0.3, 0.2, 0.08]}}
QUALITY = Quality("test", 640, 480, 16, 3)


@pytest.fixture(scope="module")
def env():
    return gym.make("binpick/BinPick-v0", recipe=SceneRecipe.from_dict(TRAY), quality=QUALITY)


@pytest.fixture(scope="module")
def trees(env):
    part = env.unwrapped.parts["holed_block"]
    return {"holed_block": compile_tree(part, Sensor.from_rig(RigSpec(), QUALITY), samples=8)}


@pytest.mark.slow
def test_the_vision_policy_picks_a_lone_block_at_its_recognised_pose(env, trees):
    part = env.unwrapped.parts["holed_block"]
    R = axis_angle_matrix(np.array([0.0, 0.0, 1.0]), 0.4)
    T = make_transform(R, [0.01, -0.005, -(np.asarray(part.mesh.vertices) @ R.T)[:, 2].min()])
    obs, info = env.reset(seed=0, options={"poses": T[None]})
    policy = VisionPolicy(env, trees=trees)
    action = policy(obs, info)
    last = policy.last
    assert last["planned"] and last["detections"] == 1
    assert np.linalg.norm(last["target"]["T_world_obj"][:3, 3] - T[:3, 3]) < 0.003
    obs, reward, terminated, truncated, info = env.step(action)
    assert (reward, terminated, info["reason"], info["picked"]) == (1.0, True, "picked", 0)


def test_the_vision_policy_needs_images():
    env = gym.make("binpick/BinPick-v0", part="holed_block", count=1, obs_mode="state")
    with pytest.raises(InputError, match=r"the env's obs_mode is 'state'; expected 'images'"):
        VisionPolicy(env, trees={})


def test_the_vision_policy_needs_a_tree_per_part(env):
    with pytest.raises(InputError, match=r"no tree for part 'holed_block'"):
        VisionPolicy(env, trees={})
