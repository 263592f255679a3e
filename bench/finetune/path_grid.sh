#!/usr/bin/env bash
# The path figure of the final Avoid study (docs/RESULTS.md): for each variant, the
# end-effector paths of BC and of the first seed's DPPO, DIA (and, on M1, Gaussian-control)
# final policies, 50 deterministic episodes with seed 0 (the episodes `dia eval` scores),
# coloured along the episode as in the paper's figure. Writes <run>/paths_time.png;
# make_results.py lays them out one row per method, one column per variant.
#
# Usage: bench/finetune/path_grid.sh [BUILD_DIR]   Environment: OUT=runs/study SEED=42 VARIANTS="m1 m2 m3"
# BUILD_DIR needs `dia plot-paths --color-by` (any build after the study's own may draw:
# drawing re-runs the same deterministic rollouts).
set -euo pipefail
cd "$(dirname "$0")/../.."
DIA="$(cd "${1:-build}" && pwd)/bin/dia"
export LD_LIBRARY_PATH="$(dirname "$(dirname "$DIA")")/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
OUT=${OUT:-runs/study}
SEED=${SEED:-42}
VARIANTS=${VARIANTS:-"m1 m2 m3"}
for v in $VARIANTS; do
  d="$OUT/avoid_$v"
  for m in bc dppo dia gauss; do
    if [ "$m" = bc ]; then run="$d/bc"; ck="$run/checkpoint/final.dia"; title="Avoid ${v^^} BC"
    else run="$d/${m}_s$SEED"; ck="$run/checkpoint/policy_51.dia"; title="Avoid ${v^^} ${m^^} seed $SEED"; fi
    [ "$m" = gauss ] && title="Avoid ${v^^} DIA Gaussian-delta control seed $SEED"
    [ -f "$ck" ] && [ -f "$run/eval.json" ] || continue  # only finished runs
    [ -f "$run/paths_time.png" ] && continue
    "$DIA" plot-paths --checkpoint "$ck" --deterministic --seed 0 --episodes 50 --threads 1 --color-by time \
      --title "$title" --out "$run/paths_time.png" > /dev/null
  done
done
