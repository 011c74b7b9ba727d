"""Bad inputs raise ValueError (or Gymnasium's errors) naming what was wrong; nothing panics."""

import gymnasium as gym
import numpy as np
import pytest

import rearrange
from conftest import SHIPPED_MODEL


@pytest.fixture
def env():
    e = gym.make(rearrange.ENV_ID).unwrapped
    e.reset(seed=0)
    return e


@pytest.mark.parametrize("action", [5, -1, 99, 2**70])
def test_actions_outside_0_to_4(env, action):
    with pytest.raises(ValueError, match=r"action .* 0..=4"):
        env.step(action)


@pytest.mark.parametrize("action", [2.5, "a", True, None, [1, 2]])
def test_actions_that_are_not_ints(env, action):
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_numpy_ints_are_actions(env):
    env.step(np.int64(2))
    env.step(np.array(2))


def test_step_before_reset_and_after_the_end():
    e = gym.make(rearrange.ENV_ID, episode_limit=1).unwrapped
    with pytest.raises(gym.error.ResetNeeded):
        e.step(0)
    e.reset(seed=0)
    assert e.step(4)[3]
    with pytest.raises(gym.error.ResetNeeded):
        e.step(0)


@pytest.mark.parametrize(
    "actions, match",
    [
        ([0, 1], r"shape \(2,\): expected \(3,\)"),
        ([[0, 1, 2]], r"shape \(1, 3\)"),
        ([0.0, 1.0, 2.0], "dtype float64"),
        ([0, 1, 5], r"action 5 .* 0..=4"),
        ([True, False, True], "dtype bool"),
    ],
)
def test_vector_actions(actions, match):
    envs = rearrange.PushVectorEnv(num_envs=3, num_threads=1)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        envs.step(np.array(actions))


@pytest.mark.parametrize(
    "options, match",
    [
        ({"sceen": {}}, r"unknown reset option\(s\) \['sceen'\]"),
        ({"distribution": "val"}, "distribution"),
        ({"obstacles": 9}, "obstacles = 9"),
        ({"obstacles": -1}, "obstacles"),
        ({"test_index": 10**6}, "test_index"),
        ({"test_index": 1, "distribution": "train"}, "test_index"),
        ({"scene": {"tool": [25, 1]}}, "scene"),
        ({"scene": 5}, "scene"),
        ({"scene": {"surface": [50, 30], "tool": [25, 1], "object": {"pos": [25, 8]},
                    "target": [30, 24], "obstacles": [{"pos": [25, 9]}]}}, "overlap"),
        ({"scene": {"tool": [25, 1], "object": {"pos": [25, 8]}, "target": [30, 24],
                    "obstacles": [], "colour": "red"}}, "colour"),
    ],
)
def test_bad_options(env, options, match):
    with pytest.raises(ValueError, match=match):
        env.reset(options=options)


def test_a_good_scene_dict_starts_that_scene(env):
    scene = {"tool": [25.0, 1.0], "object": {"pos": [25.0, 8.0]}, "target": [30.0, 24.0],
             "obstacles": [{"pos": [10.0, 20.0]}]}
    env.reset(options={"scene": scene})
    assert env.scene()["object"]["pos"] == [25.0, 8.0]
    assert env.scene()["obstacles"] == [{"pos": [10.0, 20.0], "yaw": 0.0}]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"camera": "fisheye"}, "camera='fisheye'"),
        ({"episode_limit": 0}, "episode_limit"),
        ({"friction": -0.5}, "friction = -0.5"),
        ({"distribution": "val"}, "distribution"),
        ({"obstacles": 7}, "obstacles = 7"),
        ({"render_mode": "ansi"}, "render_mode"),
        ({"render_size": 4}, "render_size"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*not in the possible render_modes")
def test_bad_make_kwargs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(rearrange.ENV_ID, **kwargs)


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5, "7"])
def test_bad_seeds(env, seed):
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=seed)


def test_bad_vector_settings():
    with pytest.raises(ValueError, match="num_envs"):
        rearrange.PushVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="num_threads"):
        rearrange.PushVectorEnv(num_envs=2, num_threads=0)
    envs = rearrange.PushVectorEnv(num_envs=2, num_threads=1)
    with pytest.raises(ValueError, match="3 seeds for 2"):
        envs.reset(seed=[1, 2, 3])
    with pytest.raises(gym.error.ResetNeeded):
        envs.step(np.array([0, 0]))


def test_bad_checkpoints(tmp_path):
    with pytest.raises(ValueError, match="cannot load .*missing.safetensors"):
        rearrange.Policy.load(tmp_path / "missing.safetensors")
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match="junk.safetensors"):
        rearrange.Policy.load(junk)
    policy = rearrange.Policy.load(SHIPPED_MODEL)
    with pytest.raises(ValueError, match="uint8"):
        policy.act(np.zeros((128, 128, 3), np.float32))
    with pytest.raises(ValueError, match=r"shape \[1, 64, 64, 3\]"):
        policy.act(np.zeros((64, 64, 3), np.uint8))
