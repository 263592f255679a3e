#!/usr/bin/env bash
# issue 12's run-directory failures, reproduced through the `dia` binary (docs/RELIABILITY.md
# "Runs"): an existing run is refused without --resume/--overwrite and --overwrite leaves
# nothing stale; a second process on a locked run dir is refused; a flipped byte anywhere in
# state_N.bin is refused on resume; config.yaml records every default; a missing
# train.n_train_itr and duplicate YAML keys are errors; logdir=/ , $HOME and a non-empty
# non-run directory are refused; progress output has no '\r' when stderr is not a TTY.
# Usage: rundir_cli.sh DIA_BINARY SOURCE_DIR
set -euo pipefail
# shellcheck source=../common/cli_checks.sh
source "$(dirname "${BASH_SOURCE[0]}")/../common/cli_checks.sh"  # fail, expect_fail
dia=$1; src=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"

# One bootstrap run gives a base policy; the other runs fine-tune it (fast).
"$dia" finetune --config "$src/configs/demo/ft_dia.yaml" --no-plot \
  "bootstrap.pretrain_config=$src/configs/demo/pretrain.yaml" bootstrap.demos_episodes=20 \
  train.n_train_itr=1 train.val_freq=0 env.n_envs=8 train.batch_size=100 logdir=boot > /dev/null 2> boot.err \
  || { cat boot.err; fail "bootstrap run"; }
# Progress on a non-TTY stderr: plain lines, no carriage returns (the live bar is TTY-only).
grep -q $'\r' boot.err && fail "'\\r' progress output in a redirected log"
grep -q "pretrain epoch" boot.err || { cat boot.err; fail "no plain progress lines"; }
base=boot/bootstrap/pretrain/checkpoint/final.dia
[ -f "$base" ] || fail "no base policy"
args=(-q --no-plot "base_policy_path=$base" train.val_freq=0 env.n_envs=8 train.batch_size=100
      train.save_model_freq=1)
ft=(finetune --config "$src/configs/demo/ft_dia.yaml" "${args[@]}")

# ---- effective config: every default recorded ------------------------------------------
"$dia" "${ft[@]}" train.n_train_itr=3 logdir=run > /dev/null
[ -f run/.dia_run ] || fail "no run marker"
grep -qE '^  n_train_itr: 3$' run/config.yaml || fail "config.yaml lacks n_train_itr"
# train.vf_coef is in the file; train.actor_weight_decay (for example) is not: its default
# must appear in the run's config.yaml all the same.
grep -q "actor_weight_decay" "$src/configs/demo/ft_dia.yaml" && fail "test premise: key present in the file"
grep -qE "^  actor_weight_decay: " run/config.yaml || { cat run/config.yaml; fail "default not recorded"; }

# ---- an existing run is refused; --overwrite leaves nothing stale -------------------------
cp run/metrics.csv metrics.before
expect_fail "already holds a run" "$dia" "${ft[@]}" train.n_train_itr=1 logdir=run
cmp -s run/metrics.csv metrics.before || fail "a refused run changed metrics.csv"
[ -f run/checkpoint/state_3.bin ] || fail "a refused run removed files"
"$dia" "${ft[@]}" train.n_train_itr=1 logdir=run --overwrite > /dev/null
[ "$(cat run/checkpoint/latest)" = 1 ] || fail "--overwrite: latest is not 1"
ls run/checkpoint | grep -qE '_(2|3)\.' && { ls run/checkpoint; fail "--overwrite left stale policy/state files"; }
[ "$(wc -l < run/metrics.csv)" -eq 2 ] || fail "--overwrite: metrics.csv has old rows"

# ---- one process per run directory ---------------------------------------------------
command -v flock > /dev/null || fail "flock(1) missing (util-linux)"
flock run/.lock sleep 30 &
holder=$!
sleep 0.5
expect_fail "in use by another dia process" "$dia" finetune -q --no-plot --resume run
expect_fail "in use by another dia process" "$dia" "${ft[@]}" train.n_train_itr=1 logdir=run --overwrite
kill "$holder"; wait "$holder" 2> /dev/null || true

# ---- a flipped byte anywhere in the trainer state is refused ------------------------------
"$dia" "${ft[@]}" train.n_train_itr=2 logdir=flip > /dev/null
echo 1 > flip/checkpoint/latest
rm flip/checkpoint/policy_2.dia flip/checkpoint/state_2.bin
st=flip/checkpoint/state_1.bin
size=$(stat -c %s "$st")
cp "$st" state.good
for off in 16 $((size / 2)) $((size - 30)) $((size - 1)); do
  cp state.good "$st"
  printf "$(printf '\\%03o' $(( ($(od -An -tu1 -j "$off" -N1 state.good) ^ 1) )))" |
    dd of="$st" bs=1 seek="$off" conv=notrunc status=none
  cmp -s "$st" state.good && fail "byte $off not flipped"
  expect_fail "trainer state" "$dia" finetune -q --no-plot --resume flip
done
cp state.good "$st"
"$dia" finetune -q --no-plot --resume flip > /dev/null || fail "intact state did not resume"

# ---- required keys, duplicate keys ---------------------------------------------------
grep -v "n_train_itr" "$src/configs/demo/ft_dia.yaml" > no_itr.yaml
expect_fail "n_train_itr': missing (required)" "$dia" finetune --config no_itr.yaml "${args[@]}" \
  logdir=no_itr
[ -e no_itr ] && fail "a refused config created its logdir"
sed 's/^  gamma: 0.99$/  gamma: 0.99\n  gamma: 0.5/' "$src/configs/demo/ft_dia.yaml" > dup.yaml
grep -c "gamma:" dup.yaml | grep -q 2 || fail "test premise: dup.yaml"
expect_fail "duplicate key 'train.gamma'" "$dia" finetune --config dup.yaml "${args[@]}" \
  train.n_train_itr=1 logdir=dup

# ---- directories that are not for a run ---------------------------------------------
expect_fail "filesystem root" "$dia" "${ft[@]}" train.n_train_itr=1 logdir=/
[ -e /.lock ] && fail "logdir=/ created /.lock"
mkdir -p fakehome
HOME=$work/fakehome expect_fail "home directory" "$dia" "${ft[@]}" train.n_train_itr=1 "logdir=$work/fakehome"
mkdir -p other && echo keep > other/notes.txt
expect_fail "holds no dia run" "$dia" "${ft[@]}" train.n_train_itr=1 logdir=other --overwrite
[ "$(cat other/notes.txt)" = keep ] && [ "$(ls -A other)" = notes.txt ] || fail "a refused logdir was modified"
expect_fail "holds no dia run" "$dia" finetune -q --no-plot --resume other
echo "run-directory checks passed"
