#!/usr/bin/env bash
# The final Avoid study of issue 9 (docs/RESULTS.md): M1, M2 and M3 x {BC, DPPO, DIA} x the
# FINAL seeds 42-46, plus on M1 the Gaussian-delta control (dia.inner_deltas=gaussian). The
# paper's protocol: configs/avoid_m{1,2,3}/ft_{dppo,dia}.yaml as shipped (51 iterations, 50
# envs, 25 decisions, K 20, K_ft 10) with the Q defaults frozen by the tuning sweep
# (docs/FINETUNE.md, "Choosing the Q defaults"). One BC policy per variant, trained with the
# DPPO recipe (configs/avoid_m*/pretrain.yaml) on the default 8 demonstrations, shared by
# every method and seed, as in the paper.
#
# Resumable: finished steps are kept (BC: checkpoint/final.dia, fine-tuning: final_eval.json,
# evaluations: eval.json); an unfinished BC or fine-tuning run continues with --resume.
# Every run's commit and start time go to OUT/provenance.txt, the load average at its end to
# OUT/study.log. docs/RESULTS.md and docs/results/ are then written by make_results.py.
#
# Usage: bench/finetune/run_results.sh [BUILD_DIR]
# Environment: OUT=runs/study  SEEDS="42 43 44 45 46"  VARIANTS="m1 m2 m3"  JOBS=2
#   METHODS="dppo dia gauss" (gauss, and noise = the authors' control dia.inner_deltas=noise,
#   run on M1 only)
#   STAGE=all|report (report = only regenerate RESULTS.md from finished runs)
#   FT_OVERRIDES="key=value ..." added to every fine-tuning run (e.g. the probe's
#   train.save_model_itrs=[5,6,7,8,9])
# DPPO's runs do not depend on DIA's Q defaults, so METHODS=dppo may run beside the tuning sweep.
# Each run uses one trainer and one env thread, and JOBS runs go side by side: results do not
# depend on the thread counts (FinetuneLoop.ThreadCountDoesNotChangeResults), and two
# single-threaded runs keep 2 cores busier than one two-threaded run. Wall time per iteration
# is measured apart, in a timing pass with nothing else of ours running (step 4).
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${OUT:-runs/study}
SEEDS=${SEEDS:-"42 43 44 45 46"}
VARIANTS=${VARIANTS:-"m1 m2 m3"}
METHODS=${METHODS:-"dppo dia gauss"}
STAGES="all report"
. bench/finetune/study_lib.sh "${1:-build}"  # DIA, JOBS, STAGE, one_thread, rev, log, provenance

bc_one() {  # variant: demonstrations, BC (DPPO recipe), deterministic eval + paths
  local v=$1 d="$OUT/avoid_$1"
  mkdir -p "$d"
  [ -f "$d/demos.hdf5" ] || "$DIA" demos --task avoid --variant "$v" --out "$d/demos.hdf5" --seed 0 > /dev/null
  if [ ! -f "$d/bc/checkpoint/final.dia" ]; then
    if [ -f "$d/bc/checkpoint/latest" ]; then
      "$DIA" pretrain --resume "$d/bc" -q > "$d/bc.log" 2>&1
    else
      rm -rf "$d/bc"; provenance "$d/bc"
      "$DIA" pretrain --config "configs/avoid_$v/pretrain.yaml" -q train_dataset_path="$d/demos.hdf5" \
        logdir="$d/bc" > "$d/bc.log" 2>&1
    fi
    log "$d/bc done"
  fi
  evaluate "$d/bc/checkpoint/final.dia" "$d/bc"
}

evaluate() {  # checkpoint dir: deterministic, 50 episodes, seed 0 for every policy
  [ -f "$2/eval.json" ] && return 0
  "$DIA" eval --checkpoint "$1" --task avoid --episodes 50 --deterministic --seed 0 --threads 1 \
    --json "$2/eval.json.tmp" --paths-png "$2/paths.png" > /dev/null
  mv "$2/eval.json.tmp" "$2/eval.json"
}

ft_one() {  # variant method seed [overrides...]
  local v=$1 m=$2 s=$3; shift 3
  local d="$OUT/avoid_$v" cfg=dia
  local run="$d/${m}_s$s"
  [ "$m" = dppo ] && cfg=dppo
  if [ ! -f "$run/final_eval.json" ]; then
    if [ -f "$run/checkpoint/latest" ]; then
      "$DIA" finetune --resume "$run" -q > "$run.log" 2>&1
    else
      rm -rf "$run"; provenance "$run"
      # shellcheck disable=SC2068
      "$DIA" finetune --config "configs/avoid_$v/ft_$cfg.yaml" -q logdir="$run" seed="$s" \
        base_policy_path="$d/bc/checkpoint/final.dia" $one_thread ${FT_OVERRIDES:-} $@ > "$run.log" 2>&1
    fi
    log "$run done"
  fi
  evaluate "$run/checkpoint/policy_51.dia" "$run"
}

pool() {  # waits for a free job slot
  while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do sleep 2; done
}

if [ "$STAGE" != report ]; then
  log "start commit $rev"
  # 1. BC per variant (the fine-tuning runs of a variant need its BC).
  for v in $VARIANTS; do pool; bc_one "$v" & done
  wait
  # 2. Fine-tuning: per seed, DPPO and DIA of every variant, so that methods share the load.
  for s in $SEEDS; do
    for v in $VARIANTS; do
      for m in $METHODS; do
        case $m in
          gauss) [ "$v" = m1 ] || continue; pool; ft_one m1 gauss "$s" dia.inner_deltas=gaussian & ;;
          noise) [ "$v" = m1 ] || continue; pool; ft_one m1 noise "$s" dia.inner_deltas=noise & ;;
          *) pool; ft_one "$v" "$m" "$s" & ;;
        esac
      done
    done
  done
  wait
  [ "$METHODS" = "dppo dia gauss" ] || { echo "METHODS=$METHODS: runs done, no probe/timing/report"; exit 0; }
  # 3. The inner-value probe (paper appendix C) on the first M1 DIA seed's final checkpoint.
  first=${SEEDS%% *}
  if [ ! -f "$OUT/probe.txt" ]; then
    "$DIA" probe --checkpoint "$OUT/avoid_m1/dia_s$first/checkpoint/policy_51.dia" --task avoid \
      --states 0,5,10,15,20 --chains 16 --seed 0 > "$OUT/probe.txt.tmp"
    "$DIA" probe --checkpoint "$OUT/avoid_m1/dia_s$first/checkpoint/policy_51.dia" --task avoid \
      --shared-latent 5 --seed 0 >> "$OUT/probe.txt.tmp"
    mv "$OUT/probe.txt.tmp" "$OUT/probe.txt"
  fi
  # 4. Timing pass: DPPO and DIA alternate (ABAB) on M1 with the shipped thread counts,
  # 4 iterations each, one at a time; iterations 1-3 (after the critic warm-up) are compared.
  for round in 1 2; do
    for m in dppo dia; do
      run="$OUT/timing/${m}_r$round"
      if [ ! -f "$run/metrics.csv" ] || [ "$(wc -l < "$run/metrics.csv")" -lt 5 ]; then
        rm -rf "$run"; mkdir -p "$OUT/timing"
        "$DIA" finetune --config "configs/avoid_m1/ft_$m.yaml" -q --no-plot logdir="$run" seed=42 \
          base_policy_path="$OUT/avoid_m1/bc/checkpoint/final.dia" train.n_train_itr=4 train.val_freq=0 \
          train.save_model_freq=100 > /dev/null
        log "$run done"
      fi
    done
  done
fi
# 4b. The return ceiling (models/README.md "Avoid: the return ceiling") and the first seed's
# final checkpoints against it, for make_results.py (OUT/ceiling.txt, its command in
# OUT/ceiling.cmd). dia_avoid_ceiling (bench/models) is newer than the study's build:
# CEILING_BUILD, default build.
if [ ! -f "$OUT/ceiling.txt" ]; then
  ceiling="$(cd "${CEILING_BUILD:-build}" && pwd)/bin/dia_avoid_ceiling"
  ck=()
  for v in $VARIANTS; do
    for m in dppo dia gauss; do
      f="$OUT/avoid_$v/${m}_s${SEEDS%% *}/checkpoint/policy_51.dia"
      [ -f "$f" ] && ck+=(--checkpoint "$f")
    done
  done
  echo "build/bin/dia_avoid_ceiling --top 3 --episodes 20 ${ck[*]}" > "$OUT/ceiling.cmd"
  "$ceiling" --top 3 --episodes 20 "${ck[@]}" > "$OUT/ceiling.txt.tmp"
  mv "$OUT/ceiling.txt.tmp" "$OUT/ceiling.txt"
fi
# 5. The path figure, coloured along the episode (needs `plot-paths --color-by`, so a build
# newer than the study's own may draw it: PLOT_BUILD, default build), then docs/RESULTS.md
# and its figures (docs/results/).
OUT="$OUT" VARIANTS="$VARIANTS" SEED="${SEEDS%% *}" bash bench/finetune/path_grid.sh "${PLOT_BUILD:-build}"
python3 bench/finetune/make_results.py "$OUT" "$VARIANTS" $SEEDS > docs/RESULTS.md.tmp
mv docs/RESULTS.md.tmp docs/RESULTS.md
echo "wrote docs/RESULTS.md"
