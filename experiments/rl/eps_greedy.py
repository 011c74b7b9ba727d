"""Do the greedy policies succeed once their two-action cycle is broken? (issue 43; docs/experiments/rl.md)

Plays each model on the near scenes near-1.json ... near-N.json (as experiments/rl/cycles.py
writes them) through the Python package, choosing a uniformly random action with probability
eps at each step and the greedy one otherwise (eps = 0: the greedy policy of `eval`), with a
fixed random stream per (eps, scene), and counts the outcomes.

Usage: python3 experiments/rl/eps_greedy.py N EPS[,EPS...] NAME=MODEL [NAME=MODEL ...]
"""
import collections
import json
import sys

import gymnasium as gym
import numpy as np

import rearrange

N = int(sys.argv[1])
epsilons = [float(e) for e in sys.argv[2].split(",")]
models = dict(a.split("=", 1) for a in sys.argv[3:])
for name, path in models.items():
    policy = rearrange.Policy.load(path)
    env = gym.make("rearrange/Push-v0", camera=policy.camera, episode_limit=150)
    for eps in epsilons:
        out = collections.Counter()
        for s in range(1, N + 1):
            rng = np.random.default_rng([s, int(eps * 1000)])
            obs, info = env.reset(options={"scene": json.load(open(f"near-{s}.json"))})
            while True:
                if rng.random() < eps:
                    a = int(rng.integers(5))
                else:
                    a = int(np.argmax(policy.q_values(obs[None])[0]))  # ties: lowest index
                obs, r, terminated, truncated, info = env.step(a)
                if terminated or truncated:
                    break
            out[info["outcome"]] += 1
        print(f"{name} eps {eps}: {N} near scenes {dict(sorted(out.items()))}", flush=True)
