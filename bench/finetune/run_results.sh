#!/usr/bin/env bash
# Generates docs/RESULTS.md: Avoid M1, BC vs DPPO vs DIA with the paper's fine-tuning
# configuration (configs/avoid_m1/ft_{dppo,dia}.yaml: 50 envs, 51 iterations, K 20, K_ft 10),
# SEEDS seeds each. Final return and success (deterministic eval, 50 episodes), learning curves,
# end-effector path plots, and DIA's per-iteration wall time against DPPO's, measured in
# the same invocation on the same machine.
#
# Usage: bench/finetune/run_results.sh [BUILD_DIR]
# Environment (defaults = the paper's configuration):
#   SEEDS="42 43 44"  ITERS=51  BC_EPOCHS=100  OUT=runs/results  LABEL=""  EXTRA=""  VARIANTS=""
# VARIANTS adds DIA runs with config overrides next to DPPO and DIA, as "name=KEY=VALUE[,KEY=VALUE];...",
# e.g. VARIANTS="dia_qstep=dia.q_target_update=step". Runs already in OUT are kept, so a
# variant can be added to a finished study.
# A reduced run (fewer iterations/seeds, or EXTRA overrides) must set LABEL, which is
# printed at the top of RESULTS.md, e.g. LABEL="REDUCED: 1 seed, 12 iterations".
set -euo pipefail
cd "$(dirname "$0")/../.."
BUILD=${1:-build}
DIA="$BUILD/bin/dia"
SEEDS=${SEEDS:-"42 43 44"}
ITERS=${ITERS:-51}
BC_EPOCHS=${BC_EPOCHS:-100}
OUT=${OUT:-runs/results}
LABEL=${LABEL:-}
EXTRA=${EXTRA:-}
VARIANTS=${VARIANTS:-}
export VARIANTS  # make_results.py reads it too
mkdir -p "$OUT"
# Which code made each run: RL amplifies last-bit differences between builds, so a run is
# reproducible with its own commit (docs/FINETUNE.md, "Open question").
rev=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
git diff --quiet HEAD 2>/dev/null || rev="$rev+uncommitted"
provenance() { echo "$1 $rev $(date -u +%Y-%m-%dT%H:%MZ)" >> "$OUT/provenance.txt"; }

# 1. Demonstrations and the BC policy (one, shared by every method and seed, as in the paper).
if [ ! -f "$OUT/bc/checkpoint/final.dia" ]; then
  "$DIA" demos --task avoid --variant m1 --out "$OUT/avoid_m1.hdf5" --episodes 100 --seed 0
  # DPPO pre-trains 15000 epochs at batch 16; on a CPU we train BC_EPOCHS at batch 128.
  "$DIA" pretrain --config configs/avoid_m1/pretrain.yaml -q train_dataset_path="$OUT/avoid_m1.hdf5" \
    logdir="$OUT/bc" train.n_epochs="$BC_EPOCHS" train.batch_size=128 train.learning_rate=1e-3 \
    train.lr_scheduler.first_cycle_steps="$BC_EPOCHS" train.lr_scheduler.warmup_steps=5 \
    train.lr_scheduler.min_lr=1e-4 train.epoch_start_ema=10 train.update_ema_freq=1 ema.decay=0.9 \
    train.save_model_freq=0
fi
BC="$OUT/bc/checkpoint/final.dia"

# 2. Fine-tuning runs, DPPO and DIA alternating per seed so both see the same machine load.
for seed in $SEEDS; do
  for method in dppo dia; do
    run="$OUT/${method}_s$seed"
    if [ ! -f "$run/final_eval.json" ]; then
      rm -rf "$run"
      provenance "$run"
      # shellcheck disable=SC2086
      "$DIA" finetune --config "configs/avoid_m1/ft_$method.yaml" -q base_policy_path="$BC" logdir="$run" \
        seed="$seed" train.n_train_itr="$ITERS" train.val_freq="$ITERS" train.save_model_freq="$ITERS" $EXTRA
    fi
  done
done

# 2b. The DIA variants, same seeds, BC policy and evaluation.
variant_names=()
IFS=';' read -ra variant_list <<< "$VARIANTS"
for v in "${variant_list[@]}"; do
  [ -n "$v" ] || continue
  name=${v%%=*}; overrides=${v#*=}
  variant_names+=("$name")
  for seed in $SEEDS; do
    run="$OUT/${name}_s$seed"
    if [ ! -f "$run/final_eval.json" ]; then
      rm -rf "$run"
      provenance "$run"
      # shellcheck disable=SC2086
      "$DIA" finetune --config configs/avoid_m1/ft_dia.yaml -q base_policy_path="$BC" logdir="$run" \
        seed="$seed" train.n_train_itr="$ITERS" train.val_freq="$ITERS" train.save_model_freq="$ITERS" \
        ${overrides//,/ } $EXTRA
    fi
  done
done

# 3. A timing pass: DPPO and DIA alternate (ABAB), 4 iterations each, nothing else of
# ours running; iterations 1-3 (after the critic warm-up iteration) are compared.
for round in 1 2; do
  for method in dppo dia; do
    run="$OUT/timing_${method}_r$round"
    if [ ! -f "$run/metrics.csv" ] || [ "$(wc -l < "$run/metrics.csv")" -lt 5 ]; then
      rm -rf "$run"
      "$DIA" finetune --config "configs/avoid_m1/ft_$method.yaml" -q --no-plot base_policy_path="$BC" \
        logdir="$run" seed=42 train.n_train_itr=4 train.val_freq=0 train.save_model_freq=100
    fi
  done
done

# 4. Evaluations and path plots (deterministic, 50 episodes, seed 0 for every policy).
"$DIA" eval --checkpoint "$BC" --task avoid --episodes 50 --deterministic --json "$OUT/bc_eval.json" \
  --paths-png "$OUT/paths_bc.png" > /dev/null
for seed in $SEEDS; do
  for method in dppo dia "${variant_names[@]}"; do
    run="$OUT/${method}_s$seed"
    "$DIA" eval --checkpoint "$run/checkpoint/policy_$ITERS.dia" --task avoid --episodes 50 --deterministic \
      --json "$run/eval.json" --paths-png "$run/paths.png" > /dev/null
  done
done

# 5. RESULTS.md
python3 bench/finetune/make_results.py "$OUT" "$ITERS" "$LABEL" $SEEDS > docs/RESULTS.md
echo "wrote docs/RESULTS.md"
