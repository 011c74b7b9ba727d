"""The vector environment equals N single environments stepped one by one, autoreset included,
and its batches do not depend on the thread count."""

import gymnasium as gym
import numpy as np
import pytest

import rearrange

N = 4
LIMIT = 9  # a short episode limit, so that every copy ends and autoresets several times
STEPS = 40


def actions(seed=3):
    return np.random.default_rng(seed).integers(0, 5, size=(STEPS, N))


def run_vector(num_threads, seed=50, camera="oblique"):
    envs = gym.make_vec(
        rearrange.ENV_ID,
        num_envs=N,
        vectorization_mode="vector_entry_point",
        episode_limit=LIMIT,
        num_threads=num_threads,
        camera=camera,
    )
    assert isinstance(envs, rearrange.PushVectorEnv) and envs.num_threads == num_threads
    out = [envs.reset(seed=seed)]
    for a in actions():
        out.append(envs.step(a))
    return out


INFO_KEYS = ("outcome", "is_success", "steps", "scene_seed", "tool", "object", "target", "obstacles")


def same_info(vector_infos, i, info):
    for key in INFO_KEYS:
        assert vector_infos["_" + key][i]
        v, s = vector_infos[key][i], info[key]
        if isinstance(s, np.ndarray):
            assert np.array_equal(v, s), key
        else:
            assert v == s, key


def test_vector_env_is_n_single_envs_with_next_step_autoreset():
    batches = run_vector(num_threads=2)
    obs0, infos0 = batches[0]
    singles = [gym.make(rearrange.ENV_ID, episode_limit=LIMIT) for _ in range(N)]
    done = [False] * N
    autoresets = 0
    for i, env in enumerate(singles):
        obs, info = env.reset(seed=50 + i)
        assert np.array_equal(obs0[i], obs)
        same_info(infos0, i, info)
    for t, acts in enumerate(actions()):
        obs_b, rew_b, term_b, trunc_b, infos_b = batches[t + 1]
        assert obs_b.shape == (N, 128, 128, 3) and rew_b.dtype == np.float64
        for i, env in enumerate(singles):
            if done[i]:
                obs, info = env.reset()
                reward, terminated, truncated = 0.0, False, False
                autoresets += 1
            else:
                obs, reward, terminated, truncated, info = env.step(int(acts[i]))
            done[i] = terminated or truncated
            assert np.array_equal(obs_b[i], obs), f"copy {i} step {t}"
            assert rew_b[i] == reward and term_b[i] == terminated and trunc_b[i] == truncated
            same_info(infos_b, i, info)
    assert autoresets >= N, "every copy autoreset at least once"


def test_one_and_two_threads_give_the_same_batches():
    one, two = run_vector(1), run_vector(2)
    for a, b in zip(one, two):
        for x, y in zip(a, b):
            if isinstance(x, dict):
                assert x.keys() == y.keys()
                for k in x:
                    assert all(np.array_equal(p, q) for p, q in zip(x[k], y[k])), k
            else:
                assert np.array_equal(x, y)


def test_seed_lists_and_unseeded_resets_continue_each_stream():
    envs = rearrange.PushVectorEnv(num_envs=2, num_threads=1)
    obs, infos = envs.reset(seed=[7, 3])
    assert list(infos["scene_seed"]) == [7, 3]
    single = gym.make(rearrange.ENV_ID)
    o7, _ = single.reset(seed=7)
    assert np.array_equal(obs[0], o7)
    obs, infos = envs.reset()
    o7_next, info = single.reset()
    assert np.array_equal(obs[0], o7_next) and infos["scene_seed"][0] == info["scene_seed"]


def test_reset_options_reach_every_copy():
    envs = rearrange.PushVectorEnv(num_envs=2, num_threads=1, camera="top_down")
    obs, infos = envs.reset(seed=1, options={"test_index": 4, "obstacles": 3})
    assert np.array_equal(obs[0], obs[1])  # the same test-set scene in both copies
    assert infos["obstacles"].shape == (2, 3, 3)
