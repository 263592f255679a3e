#!/usr/bin/env bash
# What the dia program says about words it does not understand: an unknown subcommand or
# option is named, with the nearest command or option when one is close (docs/RELIABILITY.md,
# "Other commands"). CLI11 alone printed "A subcommand is required" for `dia --bogus` and
# `dia frobnicate` alike.
# Usage: unknown_args.sh DIA_BINARY
set -euo pipefail
# shellcheck source=../common/cli_checks.sh
source "$(dirname "${BASH_SOURCE[0]}")/../common/cli_checks.sh"  # fail, expect_error
dia=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
no() { ! grep -qF -- "$1" err.txt || { cat err.txt; fail "'$1' in the error of: ${*:2}"; }; }

expect_error "unknown option '--bogus'" "$dia" --bogus
no "A subcommand is required" --bogus
expect_error "unknown command 'frobnicate'" "$dia" frobnicate
grep -qF "finetune" err.txt || { cat err.txt; fail "dia frobnicate does not list the commands"; }
expect_error "did you mean 'finetune'" "$dia" finetun --config x.yaml
expect_error "did you mean 'plot-paths'" "$dia" plot-path --out p.png
expect_error "did you mean '--version'" "$dia" --verison
# Options of a subcommand: named, with the nearest of that subcommand's options.
expect_error "unknown option '--episode'" "$dia" eval --checkpoint "$dia" --episode 3
grep -qF "did you mean '--episodes'" err.txt || { cat err.txt; fail "no suggestion for --episode"; }
expect_error "unknown option '--bogus'" "$dia" demo --runtime-only --bogus
# An option of another subcommand given before the subcommand, and a stray word.
expect_error "unknown option '--checkpoint'" "$dia" --checkpoint x.dia eval
expect_error "'stray'" "$dia" eval --checkpoint "$dia" stray
# No subcommand at all: still a usage error that lists the commands.
expect_error "finetune" "$dia"
# Nothing was written for any of these.
[ -z "$(ls -A | grep -v '^\(out\|err\)\.txt$')" ] || { ls -A; fail "files were written"; }
# Help and version still succeed.
"$dia" --help > out.txt || fail "dia --help failed"
grep -q "finetune" out.txt || fail "dia --help lists no commands"
"$dia" --version > out.txt || fail "dia --version failed"
echo "unknown commands and options are named"
