"""Which scenes each policy solves: for `rearrange eval --episodes-jsonl` files of several
policies on one scene set, the successes of each, of each pair (against the count expected if
their successes were independent), and how many scenes k of the policies solve.
Usage: python3 experiments/rl/scene_overlap.py NAME=FILE.jsonl[.gz] [NAME=FILE ...]
"""
import collections
import gzip
import itertools
import json
import sys


def successes(path):
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        rows = [json.loads(line) for line in f]
    rows.sort(key=lambda r: (r["obstacles"], r["scene"]))
    return [(r["obstacles"], r["scene"]) for r in rows], [r["outcome"] == "Success" for r in rows]


names, solved, scenes = [], [], None
for arg in sys.argv[1:]:
    name, path = arg.split("=", 1)
    keys, ok = successes(path)
    if scenes is None:
        scenes = keys
    assert keys == scenes, f"{name}: another scene set"
    names.append(name)
    solved.append(ok)
n = len(scenes)
print(f"{n} scenes")
for name, ok in zip(names, solved):
    print(f"{name}: {sum(ok)} solved")
for (a, oa), (b, ob) in itertools.combinations(zip(names, solved), 2):
    both = sum(x and y for x, y in zip(oa, ob))
    either = sum(x or y for x, y in zip(oa, ob))
    expected = sum(oa) * sum(ob) / n
    print(f"{a} & {b}: both {both} (independent: {expected:.1f}), either {either}")
counts = collections.Counter(sum(col) for col in zip(*solved))
print("scenes solved by k policies:", dict(sorted(counts.items())))
print("solved by at least one:", sum(any(col) for col in zip(*solved)))
