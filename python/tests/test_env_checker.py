"""Gymnasium's own checker, for both cameras, and the registration."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rearrange


@pytest.mark.parametrize("camera", ["oblique", "top_down"])
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_passes_without_warnings(camera, render_mode):
    env = gym.make(rearrange.ENV_ID, camera=camera, render_mode=render_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    assert [str(w.message) for w in caught] == []


def test_spaces_and_spec():
    env = gym.make(rearrange.ENV_ID)
    assert env.observation_space == gym.spaces.Box(0, 255, (128, 128, 3), np.uint8)
    assert env.action_space == gym.spaces.Discrete(5)
    assert env.unwrapped.camera == "oblique"  # the paper's camera is the default
    assert env.spec.max_episode_steps is None  # the task truncates itself at 150
    assert env.unwrapped.episode_limit == 150


def test_rgb_array_is_the_larger_human_view():
    env = gym.make(rearrange.ENV_ID, render_mode="rgb_array", camera="top_down")
    obs, _ = env.reset(seed=4)
    frame = env.render()
    assert frame.shape == (512, 512, 3) and frame.dtype == np.uint8
    # The same picture at 4x the side: downscaled by block means it is close to the observation.
    small = frame.reshape(128, 4, 128, 4, 3).mean(axis=(1, 3))
    assert np.abs(small - obs.astype(float)).mean() < 8.0
    env128 = gym.make(rearrange.ENV_ID, render_mode="rgb_array", camera="top_down", render_size=128)
    obs128, _ = env128.reset(seed=4)
    assert np.array_equal(env128.render(), obs128)


def test_episode_limit_truncates_with_the_timeout_reward():
    env = gym.make(rearrange.ENV_ID, episode_limit=3)
    env.reset(seed=0)
    # Left then right: the tool moves along the near edge, touching nothing.
    for k, a in enumerate([4, 0, 4]):
        obs, reward, terminated, truncated, info = env.step(a)
    assert (terminated, truncated) == (False, True)
    assert info["outcome"] == "timeout" and info["steps"] == 3
    assert info["reward_terms"]["term"] == -1.0
    assert reward == pytest.approx(0.1 * info["reward_terms"]["tool"] + 0.2 * info["reward_terms"]["target"] - 1.0, abs=1e-6)
