"""Appends one archived 4,000-episode run's rows and figures to the report specs of
docs/experiments/ (issue 43): its target network on the test set at 1,500 ... 4,000 episodes
and split by the straight path (rl-forks.toml), on the 1,500 scenes a count (rl-testbase-final.toml),
and four prose figures PREFIX+SEED-target-1500-4000{,-3,-4} and PREFIX+SEED-avoid-1500
(rl-prose.toml), from the files experiments/rl/evaluate.sh makes. Then `rearrange report
--spec ... --into docs/experiments/rl.md` writes the tables; the prose figures need their markers
in the page, and tests/report_tables.rs the new rl-prose count.

Usage: python3 experiments/rl/spec_rows.py RECIPE_DIR_NAME "LABEL" PREFIX SEED
e.g.   python3 experiments/rl/spec_rows.py recipe-a-her-aug-testbase-lrrise8-fall "eightfold rate falling back" lg 7
"""
import os
import sys

recipe, label, prefix, seed = sys.argv[1:5]
base = f"experiments/rl/{recipe}/seed-{seed}"
root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "experiments")
final = [f"{base}/eval-all-target-ep004000.json"] + [
    f"{base}/eval-all-target-ep004000-seed{s}.json" for s in (3, 4, 5, 6)
]
avoid = [f"{base}/eval-avoid-target-ep004000-seed{s}.json" for s in (0, 3, 4, 5, 6)]


def files(fs):
    return "[" + ", ".join(f'"{f}"' for f in fs) + "]"


forks = ""
for e in range(1500, 4001, 500):
    forks += (
        f'\n[[rows]]\nlabel = "{label}, seed {seed}, {e:,} episodes: test scenes, target network"\n'
        f'files = ["{base}/eval-test-target-ep{e:06d}.json"]\n'
    )
for band in ("free, all", "blocked, all"):
    forks += (
        f'\n[[rows]]\nlabel = "{label}, seed {seed}, 4,000 episodes: test scenes, target network, {band}"\n'
        f'files = ["{base}/breakdown-target-ep004000.json"]\nband = "{band}"\n'
    )
rows = f'\n[[rows]]\nlabel = "{label}, seed {seed}, 4,000 episodes, target network: 1,500 scenes"\nfiles = {files(final)}\n'
prose = ""
for suffix, obstacles in (("", 2), ("-3", 3), ("-4", 4)):
    prose += (
        f'\n[[figures]]\nname = "{prefix}{seed}-target-1500-4000{suffix}"\n'
        f"files = {files(final)}\nobstacles = {obstacles}\n"
    )
prose += f'\n[[figures]]\nname = "{prefix}{seed}-avoid-1500"\nfiles = {files(avoid)}\nobstacles = 2\n'
for name, text in (("rl-forks.toml", forks), ("rl-testbase-final.toml", rows), ("rl-prose.toml", prose)):
    with open(os.path.join(root, name), "a") as f:
        f.write(text)
print("appended; 4 new prose figures")
