"""The binding against trajectories written by the Rust crate (tests/pixels_vec.rs wrote
fixtures/trajectories.json; its Rust test fails when the crate no longer makes them)."""

import json
import zlib

import gymnasium as gym
import numpy as np
import pytest

import rearrange
from conftest import FIXTURES

CASES = json.loads((FIXTURES / "trajectories.json").read_text())["cases"]


def crc(obs):
    assert obs.shape == (128, 128, 3) and obs.dtype == np.uint8
    return zlib.crc32(np.ascontiguousarray(obs).tobytes())


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_same_actions_same_observations_rewards_and_final_state(case):
    env = gym.make(rearrange.ENV_ID, camera=case["camera"])
    options = None if case["pick"] == "stream" else case["pick"]
    obs, info = env.reset(seed=case["seed"], options=options)
    assert crc(obs) == case["reset_obs_crc32"]
    for t, step in enumerate(case["steps"]):
        obs, reward, terminated, truncated, info = env.step(step["action"])
        assert crc(obs) == step["obs_crc32"], f"observation after step {t}"
        assert np.float32(reward) == np.float32(step["reward"]), f"reward of step {t}"
        assert info["outcome"] == step["outcome"], f"outcome of step {t}"
        assert (terminated or truncated) == (step["outcome"] is not None)
        assert truncated == (step["outcome"] == "timeout")
    assert terminated or truncated
    assert env.unwrapped._core.state_json() == case["final_state"]
    # The same positions in info (f32 in the crate, so compared as f32).
    s = json.loads(case["final_state"])
    assert np.array_equal(info["tool"], np.float32(s["tool"]))
    assert np.array_equal(info["object"][:2], np.float32(s["object"]["pos"]))
    assert info["is_success"] == (step["outcome"] == "success")
    # The next reset without a seed is the stream's next scene.
    obs, info = env.reset()
    assert info["scene_seed"] == case["next_scene_seed"]
    assert crc(obs) == case["next_reset_obs_crc32"]
    assert env.unwrapped._core.state_json() == case["next_state"]


def test_the_fixture_covers_several_endings():
    endings = {c["steps"][-1]["outcome"] for c in CASES}
    assert len(endings) >= 2, endings
