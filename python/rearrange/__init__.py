"""rearrange: nonprehensile rearrangement from pixels (Yuan et al., ICRA 2018) for Gymnasium.

A simulated tool pushes a blue cube to a green target among red obstacles, seen through a
128x128 RGB camera, with five discrete 1 cm pushes. Simulation, rendering, rewards and the
policy network all run in the Rust crate ``rearrange``; this package is a thin binding.

``import rearrange`` registers ``rearrange/Push-v0``::

    import gymnasium as gym
    import rearrange

    env = gym.make("rearrange/Push-v0", camera="top_down")
    obs, info = env.reset(seed=7)          # the scene of `rearrange scene --seed 7`
    obs, reward, terminated, truncated, info = env.step(2)   # push forward (+Y)

    envs = gym.make_vec("rearrange/Push-v0", num_envs=8,
                        vectorization_mode="vector_entry_point")  # stepped in parallel in Rust

    policy = rearrange.Policy.load("fixtures/model/policy.safetensors")
    action = policy.act(obs)
"""

from gymnasium.envs.registration import register, registry

from . import _rearrange
from .envs import ACTION_NAMES, OUTCOMES, PushEnv, PushVectorEnv
from .policy import Policy

OBS_SIDE = _rearrange.OBS_SIDE
NUM_ACTIONS = _rearrange.NUM_ACTIONS

ENV_ID = "rearrange/Push-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="rearrange.envs:PushEnv",
        vector_entry_point="rearrange.envs:PushVectorEnv",
        # The episode limit is the task's own (`episode_limit`, 150): the environment truncates
        # itself, with the timeout's terminal reward, so no TimeLimit wrapper is added.
        max_episode_steps=None,
        disable_env_checker=False,
    )

__all__ = [
    "ACTION_NAMES",
    "ENV_ID",
    "NUM_ACTIONS",
    "OBS_SIDE",
    "OUTCOMES",
    "Policy",
    "PushEnv",
    "PushVectorEnv",
]
