#!/usr/bin/env bash
# Every program of the build answers --help and -h with its usage on stdout and exit 0,
# writes nothing, and never takes an option for a file name: make_toy_policy --help wrote a
# checkpoint named "--help"; make_random_checkpoint --help and anytime_controller --help
# exited 2.
# Usage: help.sh PROGRAM...   (each a path; the tools that write a file come first,
#        as WRITER:PATH, and are also given an option where their output path goes)
set -euo pipefail
# shellcheck source=../common/cli_checks.sh
source "$(dirname "${BASH_SOURCE[0]}")/../common/cli_checks.sh"  # fail
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
for arg in "$@"; do
  prog=${arg#WRITER:}
  name=$(basename "$prog")
  for h in --help -h; do
    rc=0
    timeout 30 "$prog" "$h" > out.txt 2> err.txt || rc=$?
    [ "$rc" = 0 ] || { cat out.txt err.txt; fail "$name $h: exit $rc"; }
    grep -qi "usage" out.txt || { cat out.txt err.txt; fail "$name $h printed no usage on stdout"; }
    [ -z "$(ls -A | grep -v '^\(out\|err\)\.txt$')" ] || { ls -A; fail "$name $h wrote a file"; }
  done
  if [ "$arg" != "$prog" ]; then
    for opt in --seed --out --version; do
      rc=0
      timeout 30 "$prog" "$opt" 3 > out.txt 2> err.txt || rc=$?
      [ "$rc" != 0 ] || fail "$name $opt 3: accepted an option as its output file"
      grep -qi "usage" err.txt || { cat err.txt; fail "$name $opt 3: no usage on stderr"; }
      [ -z "$(ls -A | grep -v '^\(out\|err\)\.txt$')" ] || { ls -A; fail "$name $opt 3 wrote a file"; }
    done
  fi
done
echo "every program answers --help"
