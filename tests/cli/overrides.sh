#!/usr/bin/env bash
# key=value overrides are blamed on the command line, not on the config file (which for
# `dia demo` is a temporary file the program wrote), and an unknown key gets the nearest
# known one (trainer/config/config.h). All of these fail while reading the config, before
# any work, and write nothing.
# Usage: overrides.sh DIA_BINARY SOURCE_DIR
set -euo pipefail
# shellcheck source=../common/cli_checks.sh
source "$(dirname "${BASH_SOURCE[0]}")/../common/cli_checks.sh"  # fail, expect_error
dia=$1 src=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
blames_command_line() {  # NEEDLE...: every needle is in err.txt, and no file is blamed
  for n in "$@"; do grep -qF -- "$n" err.txt || { cat err.txt; fail "no '$n' in: $(cat err.txt)"; }; done
  grep -qE "(\.yaml|/tmp/[^ ]*): (unknown key|key ')" err.txt && { cat err.txt; fail "a file is blamed: $(cat err.txt)"; }
  return 0
}

expect_fail "unknown key" "$dia" finetune --config "$src/configs/avoid_m1/ft_dia.yaml" train.n_train_itrr=3
blames_command_line "command line" "train.n_train_itrr=3" "did you mean 'train.n_train_itr'"
expect_fail "unknown key" "$dia" demo --out "$work/demo_run" train.n_train_itrr=3
blames_command_line "command line" "train.n_train_itrr=3" "did you mean 'train.n_train_itr'"
grep -q "dia-demo-config" err.txt && { cat err.txt; fail "the demo's temporary config is named"; }
expect_fail "unknown key" "$dia" pretrain --config "$src/configs/avoid_m1/pretrain.yaml" train.n_epoch=3
blames_command_line "command line" "train.n_epoch=3" "did you mean 'train.n_epochs'"
# A bad value typed on the command line, too.
expect_fail "train.n_train_itr" "$dia" finetune --config "$src/configs/avoid_m1/ft_dia.yaml" train.n_train_itr=abc
blames_command_line "command line" "train.n_train_itr=abc"
# A key the file has wrong still names the file, with a suggestion.
sed 's/^  gamma:/  gamm:/' "$src/configs/avoid_m1/ft_dia.yaml" > typo.yaml
grep -q "^  gamm:" typo.yaml || fail "could not make the misspelt config"
expect_fail "typo.yaml: unknown key 'train.gamm'" "$dia" finetune --config typo.yaml
grep -qF "did you mean 'train.gamma'" err.txt || { cat err.txt; fail "no suggestion for the file's key"; }
grep -q "command line" err.txt && { cat err.txt; fail "the file's key is blamed on the command line"; }
# A required key misspelt in the file: "missing", and the misspelt key is named.
sed 's/^  n_train_itr:/  n_train_itrr:/' "$src/configs/avoid_m1/ft_dia.yaml" > typo_required.yaml
grep -q "n_train_itrr:" typo_required.yaml || fail "could not make the misspelt config"
expect_fail "typo_required.yaml: key 'train.n_train_itr': missing (required)" "$dia" finetune --config typo_required.yaml
grep -qF "typo_required.yaml gives 'train.n_train_itrr'" err.txt || { cat err.txt; fail "the misspelt required key is not named"; }
# ... and one misspelt on the command line, when the file lacks it.
grep -v "^  n_train_itr:" "$src/configs/avoid_m1/ft_dia.yaml" > no_itr.yaml
expect_fail "no_itr.yaml: key 'train.n_train_itr': missing (required)" "$dia" finetune --config no_itr.yaml train.n_train_itrr=3
grep -qF "the command line gives 'train.n_train_itrr' in override 'train.n_train_itrr=3'" err.txt ||
  { cat err.txt; fail "the misspelt override of a required key is not named"; }
[ -z "$(ls -A | grep -v '^\(out\|err\)\.txt$\|\.yaml$')" ] || { ls -AR; fail "files were written"; }
echo "overrides are blamed on the command line"
