#!/usr/bin/env bash
# The paper's three configurations (Sec. V-D, Fig. 5) on the RL recipe's training mixture
# (issue 43; docs/experiments/rl.md, "The paper's three configurations on the recipe's mixture"):
# starts, or resumes from its last saved state, one run per configuration and seed, each on one
# thread, all side by side, and waits for them. A run's directory is PREFIX<config>-<seed> and
# its log PREFIX<config>-<seed>.log; its config is experiments/rl/recipe-gamma95-<config>/config.toml.
# Ctrl-C (or SIGINT to the process group: `kill -INT -- -PGID`) stops every run at the end of
# its episode with its state saved; the same command goes on from there, bit for bit.
#
#   experiments/rl/paper_configs.sh PREFIX EPISODES SEED [SEED ...]
#   e.g. experiments/rl/paper_configs.sh runs/p3- 4000 7 8
#
# `archive` copies what the docs read into experiments/rl/recipe-gamma95-<config>/seed-<seed>/:
# config.toml, eval.csv, timing.json, metrics.csv.gz, and the run's eval-*.json and
# breakdown-*.json reports (experiments/rl/evaluate.sh's, and the test-scene reports of the
# earlier checkpoints, `rearrange eval --model DIR/target-epE.safetensors --obstacles 2
# --distribution test --json DIR/eval-test-target-epE.json`):
#
#   experiments/rl/paper_configs.sh archive PREFIX SEED [SEED ...]
#
# Set REARRANGE to the binary (default: target/release/rearrange).
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${REARRANGE:-target/release/rearrange}
configs=(bc-informed bc-only neither)
usage() {
  echo "usage: $0 PREFIX EPISODES SEED [SEED ...] | $0 archive PREFIX SEED [SEED ...]" >&2
  exit 2
}
[ $# -ge 3 ] || usage
if [ "$1" = archive ]; then
  prefix=$2
  shift 2
  for seed in "$@"; do
    for c in "${configs[@]}"; do
      run="$prefix$c-$seed"
      dst="experiments/rl/recipe-gamma95-$c/seed-$seed"
      [ -f "$run/metrics.csv" ] || { echo "$0: $run has no metrics.csv" >&2; exit 1; }
      mkdir -p "$dst"
      cp "$run/config.toml" "$run/eval.csv" "$run/timing.json" "$dst/"
      gzip -9 -n -c "$run/metrics.csv" > "$dst/metrics.csv.gz"
      for f in "$run"/eval-*.json "$run"/breakdown-*.json; do
        [ -f "$f" ] && cp "$f" "$dst/"
      done
      echo "archived $run -> $dst ($(($(wc -l < "$run/metrics.csv") - 1)) episodes)"
    done
  done
  exit 0
fi
prefix=$1
episodes=$2
shift 2
[[ $episodes =~ ^[0-9]+$ ]] || usage
# Ctrl-C reaches every run (the terminal signals the whole process group); the script itself
# only waits on.
trap 'true' INT
for seed in "$@"; do
  for c in "${configs[@]}"; do
    run="$prefix$c-$seed"
    if [ -f "$run/train-state.bin" ]; then
      "$bin" train --resume "$run" --episodes "$episodes" --threads 1 >> "$run.log" 2>&1 &
    else
      "$bin" train --method dqn --config "experiments/rl/recipe-gamma95-$c/config.toml" \
        --seed "$seed" --episodes "$episodes" --threads 1 --out "$run" > "$run.log" 2>&1 &
    fi
    echo "$c, seed $seed: $run (log $run.log)"
  done
done
# A signal ends `wait` early: wait again until every run has saved its state and ended.
while [ -n "$(jobs -pr)" ]; do
  wait || true
done
