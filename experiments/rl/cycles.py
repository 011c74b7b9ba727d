"""How the greedy policies of the RL recipes end their episodes (issue 43; docs/experiments/rl.md).

Plays each model once on each of the near scenes `rearrange scene --distribution near --seed S`,
S = 1..N, with `rearrange rollout`, and counts the outcomes and the timeouts whose last 20
actions alternate between actions 1 and 5 (the tool moving +x and -x, back and forth).
Usage: python3 experiments/rl/cycles.py N BIN NAME=MODEL [NAME=MODEL ...]  (run in a scratch directory)
With DIST=test (or train) in the environment, the scenes are `scene --distribution DIST --seed S`
(2 obstacles) instead.
"""
import collections
import os
import subprocess
import sys

N = int(sys.argv[1])
bin = sys.argv[2]
models = dict(a.split("=", 1) for a in sys.argv[3:])
dist = os.environ.get("DIST", "near")
for s in range(1, N + 1):
    subprocess.run(f"{bin} scene --distribution {dist} --seed {s} > {dist}-{s}.json", shell=True, check=True)
for name, m in models.items():
    out = collections.Counter()
    for s in range(1, N + 1):
        r = subprocess.run([bin, "rollout", "--model", m, "--scene", f"{dist}-{s}.json", "--filmstrip", "filmstrip.png"],
                           capture_output=True, text=True, check=True).stdout
        oc = [l.split()[1] for l in r.splitlines() if l.startswith("outcome:")][0]
        acts = [l.split()[1:] for l in r.splitlines() if l.startswith("actions:")][0]
        tail = acts[-20:]
        alternating = len(tail) == 20 and all(a != b for a, b in zip(tail, tail[1:]))
        out[oc] += 1
        if oc == "timeout":
            out["timeout_cycle_1_5"] += alternating and set(tail) <= {"1", "5"}
            out["timeout_cycle_any2"] += alternating and len(set(tail)) == 2
    print(name, N, dict(out), flush=True)
