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
else
  "$prog" "$src/examples/train_python/point_mass.py" "$tmp/base.dia" --iterations 2 --n-envs 4 | tee "$tmp/log" ||
    fail "point_mass.py"
  grep -q "^itr 1: env steps" "$tmp/log" || fail "no second iteration"
  grep -Eq "^deterministic eval return: base -?[0-9.]+, fine-tuned -?[0-9.]+$" "$tmp/log" || fail "no evaluation"
fi
echo "examples.sh: the $mode example ran"
