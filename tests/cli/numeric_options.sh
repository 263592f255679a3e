#!/usr/bin/env bash
# Every numeric option of the dia program says what it accepts and what it got, for values
# outside its range, for 0 where 0 is not allowed, for words and for fractions where an
# integer is due (docs/RELIABILITY.md, "Other commands"). CLI11's own range check printed
# "Value -1 not in range 0.000000 to 179769313486231570814527..." (300 digits) for all of them.
# Usage: numeric_options.sh DIA_BINARY MAKE_RANDOM_CHECKPOINT
set -euo pipefail
# shellcheck source=../common/cli_checks.sh
source "$(dirname "${BASH_SOURCE[0]}")/../common/cli_checks.sh"  # fail, expect_error
dia=$1 make_ckpt=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
"$make_ckpt" tiny.dia --preset tiny > /dev/null
: > empty.hdf5

# check KIND OPTION BAD_VALUE -- COMMAND...: the command fails before any work, and its
# error names the option, what it accepts and the value it got, in a line of sane length.
check() {
  local kind=$1 opt=$2 bad=$3; shift 4
  expect_status 1 125 "$opt" timeout 60 "$dia" "$@" "$opt" "$bad"
  grep -qF -- "expects $kind, got '$bad'" err.txt ||
    { cat err.txt; fail "$* $opt $bad: the error does not say 'expects $kind, got '$bad''"; }
  awk 'length > 200 { exit 1 }' err.txt || { cat err.txt; fail "$* $opt $bad: an overlong error line"; }
  [ ! -s out.txt ] || { cat out.txt; fail "$* $opt $bad: work started (something on stdout)"; }
}
positive="a positive integer" natural="a non-negative integer" seed="a non-negative integer below 2^64"
for bad in -1 0 abc 1.5 ""; do
  check "$positive" --episodes "$bad" -- eval --checkpoint tiny.dia --task avoid
  check "$positive" --threads "$bad" -- eval --checkpoint tiny.dia --task avoid
  check "$positive" --episodes "$bad" -- demos --task avoid --variant m1 --out d.hdf5
  check "$positive" --episodes "$bad" -- plot-paths --checkpoint tiny.dia --out p.png
  check "$positive" --threads "$bad" -- plot-paths --checkpoint tiny.dia --out p.png
  check "$positive" --episodes "$bad" -- plot-flow --checkpoint tiny.dia --out p.png
  check "$positive" --calls "$bad" -- demo --runtime-only
  check "$positive" --chains "$bad" -- probe --checkpoint tiny.dia
  check "$positive" --act-steps "$bad" -- import-dppo x.pt --config c.yaml --normalization n.npz --out o.dia
done
for bad in -1 abc 1.5 ""; do
  check "$natural" --max-paths "$bad" -- plot-paths --checkpoint tiny.dia --out p.png
  check "$natural" --commit-dim "$bad" -- probe --checkpoint tiny.dia
  check "$natural" --shared-latent "$bad" -- probe --checkpoint tiny.dia
  check "$natural" --states "$bad" -- probe --checkpoint tiny.dia
done
for bad in -1 abc 1.5 18446744073709551616 ""; do
  for cmd in "eval --checkpoint tiny.dia" "demos --task avoid --variant m1 --out d.hdf5" "plot-paths --checkpoint tiny.dia --out p.png" \
             "plot-flow --checkpoint tiny.dia --out p.png" "demo --runtime-only" "probe --checkpoint tiny.dia"; do
    # shellcheck disable=SC2086
    check "$seed" --seed "$bad" -- $cmd
  done
done
for bad in 1 100001 abc; do
  check "an integer from 2 to 100000" --shared-chains "$bad" -- probe --checkpoint tiny.dia
done
for bad in -0.5 abc nan; do
  check "a non-negative number" --success-threshold "$bad" -- eval --checkpoint tiny.dia --task avoid
done
# In range, they are taken (the largest seed included).
"$dia" demo --runtime-only --calls 1 --seed 18446744073709551615 > out.txt || fail "the largest seed was refused"
echo "numeric options say what they accept and what they got"
