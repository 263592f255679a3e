#!/usr/bin/env bash
# `dia finetune --resume` in a fresh process: a 5-iteration run, and a copy of it cut back
# to its iteration-2 checkpoint and resumed by another `dia` process, must give identical
# metric rows (wall-time columns excluded). Usage: resume_cli.sh DIA_BINARY SOURCE_DIR
# [KEY=VALUE...] (extra config overrides, e.g. env.reset_at_iteration=false).
set -euo pipefail
dia=$1; src=$2; shift 2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
common=(--config "$src/configs/demo/ft_dia.yaml" -q --no-plot
        "bootstrap.pretrain_config=$src/configs/demo/pretrain.yaml" bootstrap.demos_episodes=20
        train.n_train_itr=5 train.val_freq=0 env.n_envs=8 train.batch_size=100 train.save_model_freq=1
        "$@")
"$dia" finetune "${common[@]}" logdir=full > /dev/null
cp -r full part
rm part/checkpoint/policy_{3,4,5}.dia part/checkpoint/state_{3,4,5}.bin
echo 2 > part/checkpoint/latest
"$dia" finetune -q --no-plot --resume part > /dev/null
# Every column but the wall times (t_*), chosen by the header's names.
no_times() {
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) keep[i] = ($i !~ /^t_/) }
           { s = ""; for (i = 1; i <= NF; i++) if (keep[i]) s = s (s == "" ? "" : ",") $i; print s }' "$1"
}
a=$(no_times full/metrics.csv); b=$(no_times part/metrics.csv)
[ "$(echo "$a" | wc -l)" -eq 6 ] || { echo "expected 5 rows"; exit 1; }
if [ "$a" != "$b" ]; then diff <(echo "$a") <(echo "$b"); echo "resumed run differs"; exit 1; fi
echo "resumed metrics identical over 5 iterations"
