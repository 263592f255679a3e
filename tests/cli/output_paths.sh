#!/usr/bin/env bash
# One rule for every file a dia command writes (docs/RELIABILITY.md, "Output paths"): the
# path is checked before the command starts its work; missing directories on the way are
# created (as `mkdir -p`); a path that cannot be written (under a regular file, onto a
# directory, into an unwritable directory) is an error naming the option and the path, and
# nothing is run. `dia eval --paths-png missing/p.png` used to run the whole evaluation,
# print it and only then fail, while `dia demos --out` created missing directories and
# `dia plot-paths --out` refused them.
# Usage: output_paths.sh DIA_BINARY MAKE_TOY_POLICY MAKE_RANDOM_CHECKPOINT
set -euo pipefail
# shellcheck source=../common/cli_checks.sh
source "$(dirname "${BASH_SOURCE[0]}")/../common/cli_checks.sh"  # fail, expect_error
dia=$1 make_toy=$2 make_ckpt=$3
work=$(mktemp -d)
trap 'chmod -R u+w "$work"; rm -rf "$work"' EXIT
cd "$work"
"$make_toy" toy.dia > /dev/null                       # Avoid's shapes (obs 4, action 2)
"$make_ckpt" critics.dia --preset avoid --critics > /dev/null
"$dia" demos --task avoid --variant m1 --episodes 2 --out avoid.hdf5 > /dev/null
"$dia" demos --task kitchen --variant complete --episodes 1 --out kitchen.hdf5 > /dev/null
: > a_file
mkdir a_dir
bad_paths=("$work/a_file/sub/x.out" "$work/a_file/x.out" "$work/a_dir")
if [ "$(id -u)" != 0 ]; then  # root writes into read-only directories anyway
  mkdir ro && chmod a-w ro
  bad_paths+=("$work/ro/x.out" "$work/ro/new/x.out")
fi
: > pt.pt && : > hydra.yaml && : > norm.npz && mkdir d3il

# Each command, with @ where its output path goes.
commands=(
  "eval --checkpoint toy.dia --task avoid --episodes 2 --paths-png @"
  "eval --checkpoint toy.dia --task avoid --episodes 2 --json @"
  "demos --task avoid --variant m1 --episodes 2 --out @"
  "plot-paths --dataset avoid.hdf5 --out @"
  "plot-paths --checkpoint toy.dia --episodes 2 --out @"
  "plot-flow --dataset kitchen.hdf5 --out @"
  "demo --runtime-only --calls 1 --keep @"
  "convert --weights bf16 toy.dia @"
  "probe --checkpoint critics.dia --states 0 --chains 2 --shared-chains 2 --csv @"
  "import-d3il d3il --out @"
  "import-dppo pt.pt --config hydra.yaml --normalization norm.npz --out @"
)
run_with() {  # COMMAND PATH: runs the command with @ replaced by PATH
  local words=() w
  for w in $1; do [ "$w" = @ ] && words+=("$2") || words+=("$w"); done
  timeout 120 "$dia" "${words[@]}"
}
for c in "${commands[@]}"; do
  # Cannot be written: refused before any work (nothing on stdout), naming the path.
  for bad in "${bad_paths[@]}"; do
    rc=0
    run_with "$c" "$bad" > out.txt 2> err.txt || rc=$?
    { [ "$rc" -ge 1 ] && [ "$rc" -le 125 ]; } || { cat err.txt; fail "rc $rc for: $c with $bad"; }
    grep -qF -- "$bad" err.txt || { cat err.txt; fail "the error does not name $bad for: $c"; }
    [ ! -s out.txt ] || { cat out.txt err.txt; fail "work started before the output path was refused: $c with $bad"; }
  done
  [ -z "$(ls -A a_dir)" ] || fail "something was created in a_dir by: $c"
  [ ! -d ro ] || [ -z "$(ls -A ro)" ] || fail "something was created in the unwritable directory by: $c"
done
# Missing directories are created, for every command alike (the ones that can run here:
# the importers need D3IL pickles or torch, the probe a trained policy, so they are
# checked above only).
for c in "${commands[@]:0:8}"; do
  rm -rf new
  run_with "$c" "$work/new/sub/x.out" > out.txt 2> err.txt || { cat out.txt err.txt; fail "$c into a missing directory"; }
  [ -s new/sub/x.out ] || fail "$c wrote nothing into the missing directory"
done
echo "output paths are checked first, by one rule"
