"""Does the greedy policy see its collisions coming? (issue 43; docs/experiments/rl.md)

Plays a model greedily once on each of the first N test scenes of `rearrange eval` (2 obstacles,
`test_index`), through the Python package (`rearrange/Push-v0`: the crate's simulator, camera,
reward and network), and for every episode that ends in a collision looks at its last state:
the network's Q-values there, the reward the colliding action got (terminal: the true value of
that action), and, by replaying the episode's actions from the start (the simulator is
deterministic) and then each other action instead, which of the other four would not have
ended the episode at that step. Prints the counts, the mean Q of the colliding action against
its reward, and where the safe actions ranked. The successes' count must equal `rearrange eval`'s
on the same scenes (the same greedy rule, ties to the lowest index).

Usage: python3 experiments/rl/collisions.py N MODEL   (in the venv of python/ci.sh)
"""
import sys

import gymnasium as gym
import numpy as np

import rearrange

N = int(sys.argv[1])
policy = rearrange.Policy.load(sys.argv[2])
env = gym.make("rearrange/Push-v0", camera=policy.camera, episode_limit=150)
OPTIONS = {"obstacles": 2}


def play(i, actions=None):
    """Greedy episode on test scene i, or the given actions; (Q-values, actions, rewards, outcome)."""
    obs, info = env.reset(options={**OPTIONS, "test_index": i})
    qs, acts, rewards = [], [], []
    k = 0
    while True:
        if actions is None:
            q = policy.q_values(obs[None])[0]
            a = int(np.argmin(-q))
            qs.append(q)
        else:
            if k == len(actions):
                return qs, acts, rewards, "running"
            a = actions[k]
        acts.append(a)
        obs, r, terminated, truncated, info = env.step(a)
        rewards.append(r)
        k += 1
        if terminated or truncated:
            return qs, acts, rewards, info["outcome"]


outcomes = {}
last = []  # per collision: (Q of the colliding action, its reward, Q values, safe alternatives)
for i in range(N):
    qs, acts, rewards, oc = play(i)
    outcomes[oc] = outcomes.get(oc, 0) + 1
    if oc != "collision":
        continue
    t = len(acts) - 1
    safe = []
    for b in range(rearrange.NUM_ACTIONS):
        if b == acts[t]:
            continue
        _, _, _, alt = play(i, acts[:t] + [b])
        if alt in ("running", "success"):
            safe.append(b)
    last.append((float(qs[t][acts[t]]), float(rewards[t]), qs[t], safe))

print(f"{sys.argv[2]}: {N} test scenes, 2 obstacles, greedy: {dict(sorted(outcomes.items()))}")
if last:
    q_hit = np.array([x[0] for x in last])
    r_hit = np.array([x[1] for x in last])
    with_safe = [x for x in last if x[3]]
    print(f"  collisions: {len(last)}; Q of the colliding action: mean {q_hit.mean():+.3f} "
          f"(min {q_hit.min():+.3f}, max {q_hit.max():+.3f}); its reward (terminal): mean {r_hit.mean():+.3f}")
    print(f"  with a safe alternative at the last step: {len(with_safe)} of {len(last)}; "
          f"safe alternatives in all: {sum(len(x[3]) for x in last)} of {4 * len(last)}")
    if with_safe:
        gaps = [x[0] - max(x[2][b] for b in x[3]) for x in with_safe]
        ranks = [1 + sorted((-x[2]).tolist()).index(-max(x[2][b] for b in x[3])) for x in with_safe]
        print(f"  where one existed: Q(colliding) - best safe Q: mean {np.mean(gaps):+.3f} "
              f"(median {np.median(gaps):+.3f}); rank of the best safe action: "
              f"{dict(sorted({r: ranks.count(r) for r in set(ranks)}.items()))}")
