"""How the episodes of `rearrange eval --episodes-jsonl FILE` end: the outcome counts, and how
many timeouts end in the 1 <-> 5 cycle (the last 20 actions alternate between actions 1 and 5,
the tool moving +x and -x; see docs/experiments/rl.md).
Usage: python3 experiments/rl/cycle_tails.py NAME=FILE.jsonl [NAME=FILE.jsonl ...]
"""
import collections
import json
import sys

for arg in sys.argv[1:]:
    name, path = arg.split("=", 1)
    out = collections.Counter()
    with open(path) as f:
        for line in f:
            r = json.loads(line)
            out[r["outcome"]] += 1
            if r["outcome"] == "Timeout":
                tail = r["actions"][-20:]
                alternating = len(tail) == 20 and all(a != b for a, b in zip(tail, tail[1:]))
                out["timeout_cycle_1_5"] += alternating and set(tail) <= {1, 5}
    print(name, dict(sorted(out.items())), flush=True)
