#!/usr/bin/env bash
# The small-scale DIA-vs-DPPO sweep of docs/FINETUNE.md ("The Q target schedule, measured"):
# the demo config (configs/demo/ft_dia.yaml) from one BC policy, SEEDS seeds, for DPPO, DIA
# as SPEC 6.1 specifies it, and DIA with per-step Q targets (tau 1 and 0.005). Prints a
# Markdown table of the final deterministic evaluation (50 episodes) per run. Runs already
# in OUT are kept. About 40 s per run on 2 cores.
#
# Usage: bench/finetune/demo_sweep.sh [BUILD_DIR]     Environment: SEEDS="1 2 3 4 5" OUT=runs/demo_sweep
set -euo pipefail
cd "$(dirname "$0")/../.."
DIA="${1:-build}/bin/dia"
SEEDS=${SEEDS:-"1 2 3 4 5"}
OUT=${OUT:-runs/demo_sweep}
mkdir -p "$OUT"
# One BC policy for every run: the config's own bootstrap at its seed (1).
if [ ! -f "$OUT/bc/bootstrap/pretrain/checkpoint/final.dia" ]; then
  "$DIA" finetune --config configs/demo/ft_dia.yaml -q --no-plot logdir="$OUT/bc" train.n_train_itr=1 \
    train.val_freq=0 > /dev/null 2> "$OUT/bc.log" || { cat "$OUT/bc.log"; exit 1; }
fi
BC="$OUT/bc/bootstrap/pretrain/checkpoint/final.dia"
variants=("dppo|method=dppo" "dia|dia.q_target_update=iteration" "dia_step|dia.q_target_update=step"
          "dia_step_tau005|dia.q_target_update=step dia.q_tau=0.005")
for seed in $SEEDS; do
  for v in "${variants[@]}"; do
    name=${v%%|*}; overrides=${v#*|}
    run="$OUT/${name}_s$seed"
    if [ ! -f "$run/final_eval.json" ]; then
      rm -rf "$run"
      # shellcheck disable=SC2086
      "$DIA" finetune --config configs/demo/ft_dia.yaml -q --no-plot logdir="$run" seed="$seed" \
        base_policy_path="$BC" $overrides > /dev/null
    fi
  done
done
python3 - "$OUT" $SEEDS <<'PY'
import json, statistics, sys
out, seeds = sys.argv[1], sys.argv[2:]
rows = [("dppo", "DPPO (`method=dppo`)"), ("dia", "DIA, `q_target_update: iteration` (SPEC)"),
        ("dia_step", "DIA, `step`, `q_tau: 1`"), ("dia_step_tau005", "DIA, `step`, `q_tau: 0.005`")]
print(f"| run | final return, mean ± sd over {len(seeds)} seeds | success | per seed ({', '.join(seeds)}) |")
print("|---|---|---|---|")
for name, label in rows:
    ev = [json.load(open(f"{out}/{name}_s{s}/final_eval.json")) for s in seeds]
    r = [e["mean_return"] for e in ev]
    sd = statistics.stdev(r) if len(r) > 1 else 0.0
    succ = statistics.mean(e["success_rate"] for e in ev)
    print(f"| {label} | {statistics.mean(r):.1f} ± {sd:.1f} | {succ:.2f} | {', '.join(f'{x:.1f}' for x in r)} |")
PY
