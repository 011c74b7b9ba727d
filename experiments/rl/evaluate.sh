#!/usr/bin/env bash
# The evaluations every archived RL run of issue 43 carries, made from a finished run
# directory's target-network checkpoints (a step skips a report that already exists, so the
# script can be stopped and run again):
#   eval-test-target-epE.json        the 300 test scenes with 2 obstacles, at E = 1,500 … LAST
#                                    in steps of 500 (the learning curve, `rearrange plot --evals`)
#   eval-all-target-epLAST.json      the test set, 2, 3 and 4 obstacles (300 scenes each)
#   eval-all-target-epLAST-seedS.json  `eval --seed S`, S = 3 … 6: with the test set, the
#                                    issue's 1,500 scenes per obstacle count
#   breakdown-target-epLAST.json     `eval --breakdown-json` on the 2-obstacle test scenes
#   eval-avoid-target-epLAST-seedS.json  `eval --avoid-repeats`, 2 obstacles, S = 0, 3 … 6
#   eval-test-epLAST.json            the primary network (policy-epLAST) on the 300 test scenes
# Usage: experiments/rl/evaluate.sh RUN_DIR [LAST_EPISODE (default 4000)] [THREADS (default 2)]
# Set REARRANGE to the binary (default: target/release/rearrange).
set -euo pipefail
run=${1:?usage: evaluate.sh RUN_DIR [LAST_EPISODE] [THREADS]}
last=${2:-4000}
threads=${3:-2}
bin=${REARRANGE:-target/release/rearrange}
ep() { printf 'ep%06d' "$1"; }
model() { echo "$run/target-$(ep "$1").safetensors"; }
# Every checkpoint first, so that a run that has not reached LAST is refused before any work.
for ((e = 1500; e <= last; e += 500)); do
  [ -f "$(model "$e")" ] || {
    echo "evaluate.sh: $(model "$e") does not exist (has the run reached episode $e?)" >&2
    exit 1
  }
done
once() { # once OUT ARGS…: run `eval ARGS… --json OUT` unless OUT exists
  local out=$1; shift
  if [ -f "$out" ]; then echo "kept $out"; return; fi
  echo "eval $* -> $out"
  "$bin" eval --threads "$threads" "$@" --json "$out" > /dev/null
}
for ((e = 1500; e <= last; e += 500)); do
  once "$run/eval-test-target-$(ep "$e").json" --model "$(model "$e")" --obstacles 2 --distribution test
done
final=$(model "$last")
tag="target-$(ep "$last")"
once "$run/eval-all-$tag.json" --model "$final"
for s in 3 4 5 6; do
  once "$run/eval-all-$tag-seed$s.json" --model "$final" --seed "$s"
done
if [ ! -f "$run/breakdown-$tag.json" ]; then
  echo "eval --breakdown -> $run/breakdown-$tag.json"
  "$bin" eval --threads "$threads" --model "$final" --obstacles 2 \
    --breakdown-json "$run/breakdown-$tag.json" > /dev/null
fi
for s in 0 3 4 5 6; do
  once "$run/eval-avoid-$tag-seed$s.json" --model "$final" --obstacles 2 --avoid-repeats --seed "$s"
done
once "$run/eval-test-$(ep "$last").json" --model "$run/policy-$(ep "$last").safetensors" \
  --obstacles 2 --distribution test
