"""How a training run's episodes ended, in blocks of 500 from episode 1,501 (issue 43;
docs/experiments/rl.md): the outcome counts of each block, and the minibatch steps and actions
from episode 1,501 on, read from the run's metrics.csv (or the archived metrics.csv.gz). The
training figures of the forked variants' sections (timeouts, collisions and successful episodes
per 500, minibatch steps) come from it.

Usage: python3 experiments/rl/train_outcomes.py RUN/metrics.csv[.gz] [...]
"""
import collections
import csv
import gzip
import sys

for path in sys.argv[1:]:
    f = gzip.open(path, "rt") if path.endswith(".gz") else open(path)
    rows = list(csv.DictReader(f))
    blocks = collections.defaultdict(collections.Counter)
    steps = actions = 0
    for r in rows:
        e = int(r["episode"])
        if e <= 1500:
            continue
        blocks[(e - 1501) // 500][r["outcome"]] += 1
        steps += int(r["learning_steps"] or 0)
        actions += int(r["steps"])
    print(path, "episodes", len(rows))
    for b in sorted(blocks):
        counts = ", ".join(f"{k} {v}" for k, v in sorted(blocks[b].items()))
        print(f"  {1501 + 500 * b}-{2000 + 500 * b}: {counts}")
    print(f"  from 1,501: minibatch steps {steps}, actions {actions}")
