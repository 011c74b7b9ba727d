"""How far apart the greedy policy's Q-values are (issue 43; docs/experiments/rl.md).

The action gap: at each state of a greedy episode, the best action's Q-value minus the second
best's. Going 1 cm back and then forward again ends in the state that going forward would have
reached, two steps later; with discount gamma its true return is below going forward by about
(1 - gamma^2) times the value (plus (1 - gamma) times one step's shaping), so the true gap
between "forward" and "back" is about 2 % of the value at gamma = 0.99 and 10 % at 0.95. A
network whose errors exceed that gap can rank "back" first, which is the two-action stall.

Plays each model greedily once on each of the first N test scenes of `rearrange eval`
(2 obstacles, `test_index`), through the Python package (the crate's simulator, camera, reward
and network), and prints per model: the outcomes (which must equal `rearrange eval`'s on the
same scenes), the median of the best Q-value and of the gap over every state, over the states
of episodes that succeed, and over the states of the two-action cycles that end the timeouts
(the last 20 actions alternating between two), and how the median gap compares with
(1 - gamma^2) times the median best Q-value.

Usage: python3 experiments/rl/action_gaps.py N GAMMA NAME=MODEL [NAME=MODEL ...]   (in the venv of python/ci.sh)
"""
import sys

import gymnasium as gym
import numpy as np

import rearrange

N = int(sys.argv[1])
GAMMA = float(sys.argv[2])
models = dict(a.split("=", 1) for a in sys.argv[3:])


def play(env, policy, i):
    """Greedy episode on test scene i: (Q-values per state, actions, outcome)."""
    obs, info = env.reset(options={"obstacles": 2, "test_index": i})
    qs, acts = [], []
    while True:
        q = policy.q_values(obs[None])[0]
        a = int(np.argmin(-q))  # ties to the lowest index, as `rearrange eval`
        qs.append(q)
        acts.append(a)
        obs, r, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            return np.array(qs), acts, info["outcome"]


def med(v):
    return float(np.median(v)) if len(v) else float("nan")


for name, path in models.items():
    policy = rearrange.Policy.load(path)
    env = gym.make("rearrange/Push-v0", camera=policy.camera, episode_limit=150)
    outcomes = {}
    rows = {"all": [], "success": [], "cycle": []}
    for i in range(N):
        qs, acts, oc = play(env, policy, i)
        outcomes[oc] = outcomes.get(oc, 0) + 1
        top = np.sort(qs, axis=1)[:, ::-1]
        pairs = list(zip(top[:, 0], top[:, 0] - top[:, 1]))
        rows["all"] += pairs
        if oc == "success":
            rows["success"] += pairs
        tail = acts[-20:]
        if oc == "timeout" and len(tail) == 20 and len(set(tail)) == 2 and all(
            a != b for a, b in zip(tail, tail[1:])
        ):
            rows["cycle"] += pairs[-20:]
    print(f"{name}: {N} scenes, gamma {GAMMA}, outcomes {dict(sorted(outcomes.items()))}")
    for kind, pairs in rows.items():
        if not pairs:
            print(f"  {kind:8s} no states")
            continue
        best, gap = np.array(pairs).T
        ideal = (1 - GAMMA**2) * med(best)
        print(
            f"  {kind:8s} {len(pairs):6d} states  median best Q {med(best):+.3f}  median gap "
            f"{med(gap):.4f} (mean {gap.mean():.4f})  (1 - gamma^2) x best {ideal:.4f}  "
            f"gap below that: {100 * np.mean(gap < (1 - GAMMA**2) * best):.1f} %"
        )
