#!/usr/bin/env bash
# Runs the training examples at toy size (ctest train_abi.ExampleC / train_abi.ExamplePython):
#   examples.sh c MAKE_TOY_POLICY TRAIN_POINT SOURCE_DIR
#   examples.sh python MAKE_TOY_POLICY PYTHON SOURCE_DIR
set -euo pipefail
mode=$1 make_policy=$2 prog=$3 src=$4
tmp=$(mktemp -d "${TMPDIR:-/tmp}/dia-train-example.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
fail() { echo "examples.sh: FAIL: $*" >&2; exit 1; }
"$make_policy" "$tmp/base.dia" || fail "make_toy_policy"
if [ "$mode" = c ]; then
  "$prog" "$src/examples/train_c/point.yaml" "$tmp/base.dia" "$tmp/out.dia" "$tmp/run" | tee "$tmp/log" ||
    fail "train_point"
  grep -q "^itr 2: env steps" "$tmp/log" || fail "no third iteration"
  grep -q "^wrote $tmp/out.dia" "$tmp/log" || fail "no deployed policy"
  [ "$(wc -l <"$tmp/run/metrics.csv")" = 4 ] || fail "metrics.csv does not have 3 rows"
  [ -f "$tmp/run/checkpoint/policy_3.dia" ] && [ -f "$tmp/run/config.yaml" ] || fail "run directory incomplete"
  # The C example shows no learning at this size (its train return moves no more than with
  # actor_lr 0); its README must say so plainly rather than let the figures suggest it.
  grep -q "It shows no learning" "$src/examples/train_c/README.md" ||
    fail "examples/train_c/README.md does not say the example is plumbing only"
else
  # The default run (15 iterations x 32 envs) must show learning: the mean train return of
  # the last 3 iterations beats the first 3's by 0.4 (measured: +1.08 on this base, +0.89
  # and +0.99 on make_toy_policy seeds 3 and 2; with --actor-lr 0, the no-learning
  # control, -0.01, which fails this check).
  "$prog" "$src/examples/train_python/point_mass.py" "$tmp/base.dia" --check-improvement 0.4 | tee "$tmp/log" ||
    fail "point_mass.py (or no learning shown)"
  grep -q "^itr 14: env steps" "$tmp/log" || fail "no 15th iteration"
  grep -Eq "^mean train return: first 3 iterations -?[0-9.]+, last 3 iterations -?[0-9.]+, gain [-+][0-9.]+$" "$tmp/log" ||
    fail "no train-return summary"
  grep -Eq "^deterministic eval return: base -?[0-9.]+, fine-tuned -?[0-9.]+$" "$tmp/log" || fail "no evaluation"
fi
echo "examples.sh: the $mode example ran"
