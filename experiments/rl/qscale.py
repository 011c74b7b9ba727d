"""Q-value scale against the returns the greedy policy gets (issue 43; docs/experiments/rl.md).

Plays each model greedily once on each of the near scenes `rearrange scene --distribution near
--seed S`, S = 1..N (files near-S.json in the current directory, as experiments/rl/cycles.py
writes them), through the Python package (`rearrange/Push-v0`, the crate's simulator, camera
and reward), and compares at every step the network's Q(s_t, a_t) with the discounted return
that followed, G_t = sum_k gamma^k r_{t+k} (gamma = 0.99, Table I), cut at the episode's end.
Also the Q-values of the states of a 1 <-> 5 cycle (timeouts whose last 20 actions alternate
between actions 1 and 5, numbered from 1 as `rollout` prints them; 0 and 4 here), where the
return that follows is known exactly in the limit: the cycle's own rewards, about 0.

Usage: python3 experiments/rl/qscale.py N NAME=MODEL [NAME=MODEL ...]   (in the venv of
python/ci.sh, in a directory holding near-1.json ... near-N.json)
"""
import json
import sys

import gymnasium as gym
import numpy as np

import rearrange

GAMMA = 0.99
N = int(sys.argv[1])
models = dict(a.split("=", 1) for a in sys.argv[2:])


def returns(rewards):
    g, out = 0.0, []
    for r in reversed(rewards):
        g = r + GAMMA * g
        out.append(g)
    return out[::-1]


for name, path in models.items():
    policy = rearrange.Policy.load(path)
    env = gym.make("rearrange/Push-v0", camera=policy.camera, episode_limit=150)
    by_outcome = {}
    q0_all, g0_all, cycle_q, cycle_g = [], [], [], []
    for s in range(1, N + 1):
        scene = json.load(open(f"near-{s}.json"))
        obs, info = env.reset(options={"scene": scene})
        qs, acts, rewards = [], [], []
        while True:
            q = policy.q_values(obs[None])[0]
            a = int(np.argmin(-q))  # ties to the lowest index, as the crate's greedy policy
            qs.append(q)
            acts.append(a)
            obs, r, terminated, truncated, info = env.step(a)
            rewards.append(r)
            if terminated or truncated:
                break
        g = returns(rewards)
        q_taken = [q[a] for q, a in zip(qs, acts)]
        oc = info["outcome"]
        d = by_outcome.setdefault(oc, {"episodes": 0, "q": [], "g": [], "q0": [], "g0": []})
        d["episodes"] += 1
        d["q"] += q_taken
        d["g"] += g
        d["q0"].append(float(max(qs[0])))
        d["g0"].append(g[0])
        tail = acts[-20:]
        if oc == "timeout" and set(tail) <= {0, 4} and all(x != y for x, y in zip(tail, tail[1:])):
            # The cycle's states: from its start (the first of the alternating tail) on.
            k = len(acts) - 20
            while k > 0 and acts[k - 1] in (0, 4) and acts[k - 1] != acts[k]:
                k -= 1
            cycle_q += q_taken[k:]
            cycle_g += g[k:]
    print(f"{name}: {N} near scenes, greedy, gamma {GAMMA}")
    for oc, d in sorted(by_outcome.items()):
        print(
            f"  {oc:>20}: {d['episodes']:3} episodes, {len(d['q']):5} steps; "
            f"mean Q(s,a) {np.mean(d['q']):+.3f} vs mean G {np.mean(d['g']):+.3f}; "
            f"start: mean max Q {np.mean(d['q0']):+.3f} vs mean G0 {np.mean(d['g0']):+.3f}"
        )
    if cycle_q:
        print(
            f"  {'in a 1<->5 cycle':>20}: {len(cycle_q):5} steps; mean Q(s,a) {np.mean(cycle_q):+.3f} "
            f"(min {np.min(cycle_q):+.3f}, max {np.max(cycle_q):+.3f}) vs mean G {np.mean(cycle_g):+.3f}"
        )
    sys.stdout.flush()
