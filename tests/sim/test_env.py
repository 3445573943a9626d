import json
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from scenes.errors import InputError
from scenes.grasps import Pick
from sim.policies import OraclePolicy, RandomPolicy
from sim.registration import ENV_IDS, register

register()  # the env ids, as `import binpick` does

SMALL = {"part": "holed_block", "count": 3}


def _checked(env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    return [str(w.message) for w in caught]


@pytest.mark.slow
@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_check_env_passes_without_warnings_on_every_registered_env(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    assert _checked(env) == []
    env.close()


@pytest.mark.parametrize("obs_mode", ["state", "maps"])
def test_check_env_passes_in_the_other_observation_modes(obs_mode):
    env = gym.make("binpick/BinPick-v0", obs_mode=obs_mode, **SMALL)
    assert _checked(env) == []


@pytest.mark.parametrize("obs_mode", ["images", "maps", "state"])
def test_observations_lie_in_their_declared_spaces(obs_mode):
    env = gym.make("binpick/BinPickJaw-v0", obs_mode=obs_mode, **SMALL)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    obs, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)


def _episode(env_kwargs, seed, steps):
    """An episode of ``steps`` oracle picks (they touch the pile: the physics runs)."""
    env = gym.make("binpick/BinPick-v0", **env_kwargs)
    policy = OraclePolicy(env)
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        out.append((obs, reward, terminated, truncated, info))
    return out


def test_the_same_seed_and_actions_give_the_same_episode():
    kwargs = dict(SMALL, obs_mode="images")
    a, b = _episode(kwargs, 7, 2), _episode(kwargs, 7, 2)
    assert [step[-1]["reason"] for step in a[1:]] == ["picked", "picked"]  # the pile was touched
    assert gym.utils.env_checker.data_equivalence(a, b)
    c = _episode(kwargs, 8, 0)
    assert not np.array_equal(a[0][1]["state"]["poses"], c[0][1]["state"]["poses"])  # another seed, another bin


EPISODE = """
import hashlib, json, sys
import numpy as np
sys.path.insert(0, {root!r})
from tests.sim.test_env import _episode
h = hashlib.sha256()
for step in _episode({kwargs!r}, 5, 2):
    h.update(np.ascontiguousarray(step[0]["poses"]).tobytes())
    info = step[-1]
    h.update(np.ascontiguousarray(info["state"]["poses"]).tobytes())
    h.update(repr([step[1:-1], info["reason"], info["rise"], info["cycle_time"], info["target"]]).encode())
print(h.hexdigest())
"""


def test_an_episode_is_the_same_in_another_process():
    from pathlib import Path

    root = str(Path(__file__).resolve().parents[2])
    kwargs = dict(SMALL, obs_mode="state")
    assert [s[-1]["reason"] for s in _episode(kwargs, 5, 2)[1:]] == ["picked", "picked"]
    run = [sys.executable, "-c", EPISODE.format(root=root, kwargs=kwargs)]
    digests = {subprocess.run(run, capture_output=True, text=True, check=True, cwd=root).stdout for _ in range(2)}
    assert len(digests) == 1


def test_an_episode_goes_on_from_its_pose_snapshot():
    env = gym.make("binpick/BinPick-v0", obs_mode="state", **SMALL)
    obs, info = env.reset(seed=4)
    oracle = OraclePolicy(env)
    obs, reward, *_, info = env.step(oracle(obs, info))
    assert reward == 1.0
    snapshot = obs["poses"].copy()
    again, info2 = env.reset(seed=4, options={"poses": snapshot})
    np.testing.assert_array_equal(again["poses"], obs["poses"])
    np.testing.assert_array_equal(again["present"], obs["present"])
    snapshot[:] = 0  # the env holds its own copy
    np.testing.assert_array_equal(env.unwrapped.task.ground_truth(env.unwrapped._state)["poses"], obs["poses"])
    bad = obs["poses"].copy()
    k = int(np.nonzero(obs["present"])[0][0])
    bad[k, :3, :3] = np.diag([1.0, 1.0, -1.0])
    with pytest.raises(InputError, match=rf"poses\[{k}\]: not a rigid transform"):
        env.reset(options={"poses": bad})


def test_the_shaped_reward_punishes_a_tool_that_hits_the_wall():
    env = gym.make("binpick/BinPick-v0", part="holed_block", count=1, obs_mode="state", reward="shaped")
    env.reset(seed=0)
    into_wall = np.array([1.0, 0.0, -0.8, 1.0, 0.0], dtype=np.float32)  # at the +x wall, travelling into it
    obs, reward, terminated, truncated, info = env.step(into_wall)
    assert (info["reason"], reward) == ("collision", -0.1)


def _lone(obs_mode="state", gripper="suction"):
    return gym.make("binpick/BinPick-v0", part="holed_block", count=1, obs_mode=obs_mode,
                    gripper="suction" if gripper == "suction" else "parallel_jaw")


@pytest.mark.parametrize("gripper", ["suction", "parallel_jaw"])
def test_the_oracle_picks_a_lone_part(gripper):
    env = _lone(gripper=gripper)
    obs, info = env.reset(seed=3)
    obs, reward, terminated, truncated, info = env.step(OraclePolicy(env)(obs, info))
    assert (reward, terminated, truncated, info["reason"], info["picked"], info["remaining"]) == (1.0, True, False,
                                                                                                  "picked", 0, 0)
    assert not obs["present"].any()


def test_a_pick_in_empty_space_fails_and_says_why():
    env = _lone()
    obs, info = env.reset(seed=3)
    T = info["state"]["poses"][0]
    far = np.array([-0.12 if T[0, 3] > 0 else 0.12, -0.08 if T[1, 3] > 0 else 0.08, 0.02])
    coding = env.unwrapped.coding
    obs, reward, terminated, truncated, info = env.step(coding.encode(Pick("suction", far, np.array([0, 0, -1.0]))))
    assert (reward, terminated, info["reason"], info["picked"], info["target"], info["remaining"]) == (
        0.0, False, "nothing_there", -1, -1, 1)
    np.testing.assert_array_equal(obs["poses"][0], T)


def test_truncated_after_the_failures_in_a_row():
    env = gym.make("binpick/BinPick-v0", part="holed_block", count=1, obs_mode="state", max_failures=2)
    obs, info = env.reset(seed=3)
    nowhere = env.unwrapped.coding.encode(Pick("suction", np.array([0.0, 0.0, 0.19]), np.array([0, 0, -1.0])))
    flags = [env.step(nowhere)[2:4] for _ in range(2)]
    assert flags == [(False, False), (False, True)]


@pytest.mark.parametrize("action, match", [
    (np.array([np.nan, 0, 0, 0, 0], dtype=np.float32), "not finite"),
    (np.array([0, 0, 0, 0, 2.0], dtype=np.float32), r"action\[4\] = 2; expected every value in \[-1, 1\]"),
    (np.zeros(7, dtype=np.float32), r"expected \(5,\) for the suction gripper"),
])
def test_bad_actions_raise_the_documented_error(action, match):
    env = _lone()
    env.reset(seed=0)
    with pytest.raises(InputError, match=match):
        env.step(action)


def test_bad_arguments_are_refused_in_one_line():
    with pytest.raises(InputError, match=r"obs_mode 'pixels'; expected one of images, maps, state"):
        gym.make("binpick/BinPick-v0", obs_mode="pixels")
    with pytest.raises(InputError, match=r"gripper 'magnet'"):
        gym.make("binpick/BinPick-v0", gripper="magnet")
    with pytest.raises(InputError, match=r"count 0; expected a positive integer"):
        gym.make("binpick/BinPick-v0", count=0)
    point_lights = {"parts": [{"part": "holed_block", "count": 1}], "rig": {"light_kind": "point"}}
    with pytest.raises(InputError, match=r"light_kind 'point' with obs_mode 'images'.*expected 'directional'"):
        gym.make("binpick/BinPick-v0", recipe=point_lights)
    gym.make("binpick/BinPick-v0", recipe=point_lights, obs_mode="state")  # the ground truth needs no lights
    env = _lone()
    with pytest.raises(InputError, match=r"step\(\) before reset\(\)"):
        env.unwrapped.step(env.action_space.sample())
    with pytest.raises(InputError, match=r"2 parts; this env's observation space holds 1"):
        env.reset(options={"recipe": {"parts": [{"part": "holed_block", "count": 2}]}})


def test_observations_do_not_alias_the_env():
    env = _lone()
    obs, info = env.reset(seed=2)
    truth = obs["poses"].copy()
    obs["poses"][:] = 0
    info["state"]["poses"][:] = 0
    again = env.unwrapped.task.ground_truth(env.unwrapped._state)
    np.testing.assert_array_equal(again["poses"], truth)


def test_render_and_close():
    env = gym.make("binpick/BinPick-v0", render_mode="rgb_array", obs_mode="state", **SMALL)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (240, 640, 3)
    assert frame.std() > 5  # a picture, not a blank
    env.close()
    env.close()  # idempotent


def test_async_vector_env():
    # images: the forked workers render, after this process has
    envs = gym.make_vec("binpick/BinPick-v0", num_envs=2, vectorization_mode="async", **SMALL)
    try:
        obs, info = envs.reset(seed=[1, 2])
        assert obs["images"].shape == (2, 2, 3, 120, 160)
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert reward.shape == (2,) and json.dumps(list(info["reason"]))
    finally:
        envs.close()


def test_the_random_policy_is_seeded_and_leaves_the_env_alone():
    env = _lone()
    env.action_space.seed(11)
    expected = env.action_space.sample()
    env.action_space.seed(11)
    a, b = RandomPolicy(env, seed=3), RandomPolicy(env, seed=3)
    first = [a(None, None) for _ in range(3)]
    np.testing.assert_array_equal(first, [b(None, None) for _ in range(3)])
    np.testing.assert_array_equal(env.action_space.sample(), expected)  # the env's space was not reseeded
    a.reset(seed=3)
    np.testing.assert_array_equal(a(None, None), first[0])


def test_run_policy_counts_successes_per_action_source():
    """binpick.picking.run_policy: a policy that says where each action came from
    (``last["source"]``) gets its attempts and successes per source: a pick into empty space,
    then the oracle's pick of the lone part."""
    from binpick.picking import run_policy

    env = _lone()
    oracle = OraclePolicy(env)

    class Scripted:
        name = "scripted"

        def reset(self, *, seed=None):
            self.calls, self.last = 0, {}

        def __call__(self, obs, info):
            self.calls += 1
            if self.calls == 1:
                self.last = {"source": "maps", "planned": True}
                corner = Pick("suction", np.array([0.14, 0.09, 0.01]), np.array([0, 0, -1.0]))
                return env.unwrapped.coding.encode(corner)
            self.last = {"source": "model", "planned": True}
            return oracle(obs, info)

    out = run_policy(env, Scripted(), [3])
    assert (out["attempts"], out["successes"]) == (2, 1)
    assert out["sources"] == {"maps": {"attempts": 1, "successes": 0}, "model": {"attempts": 1, "successes": 1}}


@pytest.mark.parametrize("gives_up", [True, False])
def test_run_policy_ends_a_bin_when_a_policy_that_may_give_up_has_only_a_blind_pick(gives_up):
    """A policy whose ``last["planned"]`` is false (a blind pick) ends the bin there, counted as
    given up, when its ``gives_up`` is true; otherwise the pick is made and fails."""
    from binpick.picking import run_policy

    env = _lone()

    class Blind:
        name = "blind"

        def reset(self, *, seed=None):
            self.last = {}

        def __call__(self, obs, info):
            self.last = {"source": "blind", "planned": False}
            return env.unwrapped.coding.encode(Pick("suction", np.array([0.14, 0.09, 0.01]), np.array([0, 0, -1.0])))

    policy = Blind()
    policy.gives_up = gives_up
    out = run_policy(env, policy, [3])
    assert out["gave_up"] == int(gives_up)
    task = env.unwrapped.task
    assert out["attempts"] == (0 if gives_up else min(task.pick_budget, task.max_failures))
    assert out["successes"] == 0
