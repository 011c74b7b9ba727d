"""rearrange.Policy runs the crate's checkpoints: the shipped model on the first 20 test scenes
of each obstacle count acts exactly as `rearrange eval` (fixtures/eval-first-20.jsonl, written
by the CLI: see fixtures/README.md)."""

import json

import gymnasium as gym
import numpy as np
import pytest

import rearrange
from conftest import FIXTURES, SHIPPED_MODEL

EPISODES = [json.loads(line) for line in (FIXTURES / "eval-first-20.jsonl").read_text().splitlines()]
SUMMARIES = json.loads((FIXTURES / "eval-first-20.json").read_text())


def test_shipped_model_on_the_first_20_test_scenes_is_rearrange_eval():
    policy = rearrange.Policy.load(SHIPPED_MODEL)
    assert policy.camera == "top_down"
    env = gym.make(rearrange.ENV_ID, camera=policy.camera)
    policy.check_env(env)
    successes = {}
    for ep in EPISODES:
        obs, info = env.reset(options={"test_index": ep["scene"], "obstacles": ep["obstacles"]})
        acts, ret = [], np.float32(0)
        while True:
            a = policy.act(obs)
            obs, reward, terminated, truncated, info = env.step(a)
            acts.append(a + 1)  # eval's episode files number actions from 1, as the paper
            ret = np.float32(ret + np.float32(reward))
            if terminated or truncated:
                break
        assert acts == ep["actions"], f"{ep['obstacles']} obstacles, scene {ep['scene']}"
        assert info["outcome"] == {"Success": "success", "Collision": "collision",
                                   "ToolOutOfBounds": "tool_out_of_bounds",
                                   "ObjectOutOfBounds": "object_out_of_bounds",
                                   "Timeout": "timeout"}[ep["outcome"]]
        assert ret == np.float32(ep["episode_return"])
        successes[ep["obstacles"]] = successes.get(ep["obstacles"], 0) + info["is_success"]
    assert successes == {s["obstacles"]: s["successes"] for s in SUMMARIES}
    assert sum(s["scenes"] for s in SUMMARIES) == len(EPISODES) == 60


def test_q_values_batch_and_single_agree():
    policy = rearrange.Policy.load(SHIPPED_MODEL)
    envs = rearrange.PushVectorEnv(num_envs=3, camera="top_down", num_threads=1)
    obs, _ = envs.reset(seed=0)
    q = policy.q_values(obs)
    assert q.shape == (3, 5) and q.dtype == np.float32
    for i in range(3):
        assert np.array_equal(policy.q_values(obs[i]), q[i])
        assert policy.act(obs[i]) == int(np.argmax(q[i]))
    assert list(policy.act(obs)) == [int(np.argmax(r)) for r in q]


def test_policy_refuses_an_env_of_another_camera():
    env = gym.make(rearrange.ENV_ID, camera="oblique")
    with pytest.raises(ValueError, match="top_down camera.*oblique"):
        rearrange.Policy.load(SHIPPED_MODEL, env=env)
    with pytest.raises(ValueError, match="top_down"):
        rearrange.Policy.load(SHIPPED_MODEL).check_env(rearrange.PushVectorEnv(num_envs=1))
    rearrange.Policy.load(SHIPPED_MODEL, env=gym.make(rearrange.ENV_ID, camera="top_down"))
