"""An independent DQN on rearrange/Push-v0: Stable-Baselines3's, with the paper's learning
hyper-parameters (Yuan et al., ICRA 2018, Table I), as a check of our `train --method dqn`.

    pip install ./python stable-baselines3 torch
    python python/examples/sb3_dqn.py --steps 600000 --out runs/sb3-dqn-seed-7

Table I, as SB3 arguments:
  * Adam, learning rate 1e-4; minibatch 32; discount 0.99;
  * soft target update tau = 0.001 after every minibatch step (tau=0.001,
    target_update_interval=1);
  * exploration by episodes, not by steps: episodes 1..K1 = 200 explore only, then the
    probability of exploiting rises linearly to 1 at episode K2 = 5000 (Eq. 8), so
    epsilon(k) = 1 - P_exploit(k) is set at every step from SB3's episode count;
  * the replay buffer holds 50,000 uint8 frames (`--buffer`; the paper's 200,000 frames of
    128x128x3 would take 9.8 GB, twice that without optimize_memory_usage).
Not the paper's: the network is SB3's CnnPolicy (Nature DQN's CNN), exploration is uniform
(the paper's informed sampler and buffer control are what `rearrange train --method dqn
--no-buffer-control --uniform-exploration` switches off, the configuration to compare with),
and SB3 learns every 4 environment steps (train_freq=4) after 1,000 steps in the buffer.

At the end it evaluates the greedy policy on the first `--eval-scenes` test scenes of
`rearrange eval` (2 obstacles) and prints the success count; `--out` keeps the SB3 model and a
JSON summary. Not run in CI.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import time

import gymnasium as gym
import numpy as np

import rearrange


def p_exploit(k: int, k1: int, k2: int) -> float:
    """The paper's Eq. 8 (read as the affine ramp, as src/dqn/schedule.rs does)."""
    if k <= k1:
        return 0.0
    if k >= k2:
        return 1.0
    return (k - k1) / (k2 - k1)


def make_model(env, args):
    from stable_baselines3 import DQN

    class EpisodeScheduledDQN(DQN):
        """SB3's DQN whose epsilon follows the paper's per-episode schedule."""

        def _on_step(self) -> None:
            super()._on_step()
            # SB3 counts finished episodes in _episode_num; the next one is episode k (1-based).
            k = self._episode_num + 1
            self.exploration_rate = 1.0 - p_exploit(k, args.k1, args.k2)
            self.logger.record("rollout/exploration_rate", self.exploration_rate)

    return EpisodeScheduledDQN(
        "CnnPolicy",
        env,
        learning_rate=1e-4,
        batch_size=32,
        gamma=0.99,
        tau=0.001,
        target_update_interval=1,
        train_freq=4,
        gradient_steps=1,
        learning_starts=1000,
        buffer_size=args.buffer,
        # One copy of each frame (next observations are the following slot): half the memory.
        optimize_memory_usage=True,
        replay_buffer_kwargs={"handle_timeout_termination": False},
        exploration_initial_eps=1.0,
        exploration_final_eps=0.0,
        seed=args.seed,
        device="cpu",
        verbose=0,
    )


def evaluate(model, camera: str, scenes: int, obstacles: int = 2) -> dict:
    env = gym.make(rearrange.ENV_ID, camera=camera)
    outcomes = []
    for i in range(scenes):
        obs, info = env.reset(options={"test_index": i, "obstacles": obstacles})
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(int(action))
            if terminated or truncated:
                outcomes.append(info["outcome"])
                break
    return {
        "scenes": scenes,
        "obstacles": obstacles,
        "successes": outcomes.count("success"),
        "outcomes": {o: outcomes.count(o) for o in sorted(set(outcomes))},
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=600_000, help="environment steps (default: the paper's 10,000 episodes at ~60 actions)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--camera", choices=["oblique", "top_down"], default="oblique")
    ap.add_argument("--buffer", type=int, default=50_000, help="replay buffer frames")
    ap.add_argument("--k1", type=int, default=200)
    ap.add_argument("--k2", type=int, default=5000)
    ap.add_argument("--eval-scenes", type=int, default=300)
    ap.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    ap.add_argument("--out", type=pathlib.Path, default=None)
    args = ap.parse_args()

    import torch

    torch.set_num_threads(args.threads)
    env = gym.make(rearrange.ENV_ID, camera=args.camera)
    env.reset(seed=args.seed)  # the scene stream of `train --method dqn --seed S`'s episodes 1, 2, ...
    model = make_model(env, args)
    t0 = time.time()
    model.learn(total_timesteps=args.steps)
    train_s = time.time() - t0
    result = {
        "env_steps": args.steps,
        "episodes": int(model._episode_num),
        "train_seconds": round(train_s, 1),
        "seed": args.seed,
        "camera": args.camera,
        "buffer": args.buffer,
        "eval": evaluate(model, args.camera, args.eval_scenes),
    }
    print(json.dumps(result, indent=2))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        model.save(args.out / "sb3-dqn.zip")
        tmp = args.out / "summary.json.tmp"
        tmp.write_text(json.dumps(result, indent=2) + "\n")
        os.replace(tmp, args.out / "summary.json")


if __name__ == "__main__":
    main()
