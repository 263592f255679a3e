#!/usr/bin/env bash
# Recipe v2 (the study ran before dia.recipe existed): rerun it with dia.recipe=v2 and the configs
# of commit b936444 (git show b936444:configs/demo/ft_dia.yaml).
# The Q-default sweep of issue 9 (docs/FINETUNE.md, "Choosing the Q defaults"): DIA with
# several Q-training settings (dia.q_target, q_batch_size, q_update_epochs,
# q_replay_iterations, q_target_update), plus DPPO and the first SPEC 6.1 schedule as
# references, on the TUNING seeds only (0 1 2; the final study uses 42-46). Every arm
# fine-tunes the same BC policy. Resumable: a finished run (final_eval.json) is kept, an
# unfinished one is continued with --resume. Prints a Markdown table (bench/finetune/q_sweep_table.py).
#
# Usage: bench/finetune/q_sweep.sh [BUILD_DIR]
# Environment: CONFIG=configs/demo/ft_dia.yaml  BASE=<bc .dia> (default: the demo config's
#   own bootstrap BC)  SEEDS="0 1 2"  OUT=runs/q_sweep  JOBS=2  ARMS="name|overrides;..."
set -euo pipefail
cd "$(dirname "$0")/../.."
DIA="$(cd "${1:-build}" && pwd)/bin/dia"
# The build's own libdia, also when the binary was copied out of its tree (a frozen study build).
export LD_LIBRARY_PATH="$(dirname "$(dirname "$DIA")")/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
CONFIG=${CONFIG:-configs/demo/ft_dia.yaml}
SEEDS=${SEEDS:-"0 1 2"}
OUT=${OUT:-runs/q_sweep}
JOBS=${JOBS:-2}
mkdir -p "$OUT"
if [ -z "${BASE:-}" ]; then
  BASE="$OUT/bc/bootstrap/pretrain/checkpoint/final.dia"
  if [ ! -f "$BASE" ]; then
    "$DIA" finetune --config "$CONFIG" -q --no-plot logdir="$OUT/bc" train.n_train_itr=1 train.val_freq=0 \
      > /dev/null 2> "$OUT/bc.log" || { cat "$OUT/bc.log"; exit 1; }
  fi
fi
DEFAULT_ARMS="dppo|method=dppo;\
first_spec|dia.q_target_update=iteration dia.q_batch_size=625 dia.q_update_epochs=5;\
td0_b128_e20|dia.q_target=td0 dia.q_batch_size=128 dia.q_update_epochs=20;\
td0_b64_e50|dia.q_target=td0 dia.q_batch_size=64 dia.q_update_epochs=50;\
gae_b64_e50|dia.q_target=gae_return dia.q_batch_size=64 dia.q_update_epochs=50;\
gae_b64_e50_r4|dia.q_target=gae_return dia.q_batch_size=64 dia.q_update_epochs=50 dia.q_replay_iterations=4"
ARMS=${ARMS:-$DEFAULT_ARMS}
{
  echo "commit $(git rev-parse --short HEAD)$(git diff --quiet || echo '+dirty')"
  echo "config $CONFIG base $BASE seeds $SEEDS started $(date -u +%FT%TZ) load $(cut -d' ' -f1-3 /proc/loadavg)"
} >> "$OUT/sweep.log"

run_one() {  # name seed overrides...
  local name=$1 seed=$2; shift 2
  local run="$OUT/${name}_s$seed"
  [ -f "$run/final_eval.json" ] && return 0
  if [ -f "$run/checkpoint/latest" ]; then
    "$DIA" finetune --resume "$run" -q --no-plot > "$run.log" 2>&1
  else
    rm -rf "$run"
    # shellcheck disable=SC2068
    "$DIA" finetune --config "$CONFIG" -q logdir="$run" seed="$seed" base_policy_path="$BASE" \
      train.save_model_freq=5 $@ > "$run.log" 2>&1
  fi
  echo "$name s$seed done $(date -u +%FT%TZ) load $(cut -d' ' -f1-3 /proc/loadavg)" >> "$OUT/sweep.log"
}

IFS=';' read -r -a arms <<< "$ARMS"
for seed in $SEEDS; do
  for a in "${arms[@]}"; do
    name=${a%%|*}; ov=${a#*|}
    while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do sleep 2; done
    # shellcheck disable=SC2086
    run_one "$name" "$seed" $ov &
  done
done
wait
python3 bench/finetune/q_sweep_table.py "$OUT" "$ARMS" $SEEDS
