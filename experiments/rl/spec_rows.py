"""Appends one archived 4,000-episode run's rows and figures to the report specs of
docs/experiments/ (issue 43): its target network on the test set at 1,500 ... 4,000 episodes
and split by the straight path (rl-forks.toml), on the 1,500 scenes a count (rl-testbase-final.toml),
and four prose figures PREFIX+SEED-target-1500-4000{,-3,-4} and PREFIX+SEED-avoid-1500
(rl-prose.toml), from the files experiments/rl/evaluate.sh makes. Then `rearrange report
--spec ... --into docs/experiments/rl.md` writes the tables; the prose figures need their markers
in the page, and tests/report_tables.rs the new rl-prose count.

Usage: python3 experiments/rl/spec_rows.py RECIPE_DIR_NAME "LABEL" PREFIX SEED [LAST [FIRST]]
e.g.   python3 experiments/rl/spec_rows.py recipe-a-her-aug-testbase-lrrise8-fall "eightfold rate falling back" lg 7
A run extended past 4,000 episodes (`train --resume DIR --episodes LAST`) adds its rows from FIRST
(default 1,500) to LAST and the figures PREFIX+SEED-target-1500-LAST{,-3,-4} and
PREFIX+SEED-avoid-1500-LAST, e.g. `... gamma95 "eightfold rate, gamma 0.95" lw 7 6000 4500`.
"""
import os
import sys

recipe, label, prefix, seed = sys.argv[1:5]
last = int(sys.argv[5]) if len(sys.argv) > 5 else 4000
first = int(sys.argv[6]) if len(sys.argv) > 6 else 1500
tag = f"ep{last:06d}"
# The figures of a 4,000-episode run keep their first names.
ends = ("-1500-4000", "-1500") if last == 4000 else (f"-1500-{last}", f"-1500-{last}")
base = f"experiments/rl/{recipe}/seed-{seed}"
root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "experiments")
final = [f"{base}/eval-all-target-{tag}.json"] + [
    f"{base}/eval-all-target-{tag}-seed{s}.json" for s in (3, 4, 5, 6)
]
avoid = [f"{base}/eval-avoid-target-{tag}-seed{s}.json" for s in (0, 3, 4, 5, 6)]


def files(fs):
    return "[" + ", ".join(f'"{f}"' for f in fs) + "]"


forks = ""
for e in range(first, last + 1, 500):
    forks += (
        f'\n[[rows]]\nlabel = "{label}, seed {seed}, {e:,} episodes: test scenes, target network"\n'
        f'files = ["{base}/eval-test-target-ep{e:06d}.json"]\n'
    )
for band in ("free, all", "blocked, all"):
    forks += (
        f'\n[[rows]]\nlabel = "{label}, seed {seed}, {last:,} episodes: test scenes, target network, {band}"\n'
        f'files = ["{base}/breakdown-target-{tag}.json"]\nband = "{band}"\n'
    )
rows = f'\n[[rows]]\nlabel = "{label}, seed {seed}, {last:,} episodes, target network: 1,500 scenes"\nfiles = {files(final)}\n'
prose = ""
for suffix, obstacles in (("", 2), ("-3", 3), ("-4", 4)):
    prose += (
        f'\n[[figures]]\nname = "{prefix}{seed}-target{ends[0]}{suffix}"\n'
        f"files = {files(final)}\nobstacles = {obstacles}\n"
    )
prose += f'\n[[figures]]\nname = "{prefix}{seed}-avoid{ends[1]}"\nfiles = {files(avoid)}\nobstacles = 2\n'
for name, text in (("rl-forks.toml", forks), ("rl-testbase-final.toml", rows), ("rl-prose.toml", prose)):
    with open(os.path.join(root, name), "a") as f:
        f.write(text)
print("appended; 4 new prose figures")
