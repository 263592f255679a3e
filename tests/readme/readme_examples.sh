#!/usr/bin/env bash
# The README's examples run as printed: its C block compiles against include/dia.h and
# libdia and acts, its Python block acts through bindings/python, both on one random-weight
# Avoid checkpoint named avoid.dia, and they print the same first action. Also: the two
# commands open the README exactly as scripts/check-fresh.sh --readme runs them, and the
# README stays a page a newcomer reads in minutes (at most 150 lines).
# Usage: readme_examples.sh SOURCE_DIR LIBDIA MAKE_RANDOM_CHECKPOINT PYTHON3
set -euo pipefail
# shellcheck source=../common/cli_checks.sh
source "$(dirname "${BASH_SOURCE[0]}")/../common/cli_checks.sh"  # fail
src=$1 libdia=$2 make_ckpt=$3 python=$4
readme=$src/README.md
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"

# block LANG: the first fenced code block of that language.
block() { awk -v lang="$1" '$0 == "```" lang { on = 1; next } on && $0 == "```" { exit } on { print }' "$readme"; }

[ "$(sed -n 3,5p "$readme")" = '```sh
bash scripts/demo.sh   # install what is missing, build, run the main job: a short DIA fine-tuning demo
bash scripts/test.sh   # install what is missing, build, run every test (what CI runs)' ] ||
  fail "the README does not open with the two commands"
lines=$(wc -l < "$readme")
[ "$lines" -le 150 ] || fail "README.md has $lines lines (at most 150)"

block c > act.c
block python > act.py
[ -s act.c ] && [ -s act.py ] || fail "no C or no Python block in the README"
"$make_ckpt" avoid.dia --preset avoid > /dev/null
cc -std=c99 -Wall -Werror act.c -I"$src/include" -L"$(dirname "$libdia")" -ldia \
  -Wl,-rpath,"$(dirname "$libdia")" -o act || fail "the README's C example does not compile"
./act > c.txt || { cat c.txt; fail "the README's C example failed"; }
DIA_LIBRARY=$libdia PYTHONPATH=$src/bindings/python PYTHONDONTWRITEBYTECODE=1 "$python" act.py > py.txt ||
  { cat py.txt; fail "the README's Python example failed"; }
grep -Eq '^first action -?[0-9]+\.[0-9]{4} -?[0-9]+\.[0-9]{4}$' c.txt || { cat c.txt; fail "the C example printed no action"; }
cmp -s c.txt py.txt || { cat c.txt py.txt; fail "the C and Python examples disagree"; }
echo "README examples: $(cat c.txt) (C and Python)"
