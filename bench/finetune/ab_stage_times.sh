#!/usr/bin/env bash
# Before/after stage times of two `dia` binaries on one fine-tuning config, run
# alternately (A, B, A, B, ...) so both see the same load drift on a shared machine.
# Prints, per binary, each stage's minimum over rounds and over iterations >= FIRST.
#
# Usage: bench/finetune/ab_stage_times.sh DIA_A DIA_B CONFIG BASE_POLICY ITRS FIRST ROUNDS [overrides...]
# e.g.   bench/finetune/ab_stage_times.sh /old/bin/dia build/bin/dia configs/avoid_m1/ft_dia.yaml \
#          runs/avoid_m1/pretrain/checkpoint/final.dia 3 1 2
set -euo pipefail
[ $# -ge 7 ] || { sed -n 2,9p "$0"; exit 2; }
A=$1 B=$2 CFG=$3 BASE=$4 ITRS=$5 FIRST=$6 ROUNDS=$7
shift 7
OUT=$(mktemp -d /tmp/dia-ab.XXXXXX)
trap 'rm -rf "$OUT"' EXIT
echo "ab_stage_times: $CFG, $ITRS iterations (min over >= $FIRST), $ROUNDS rounds; load $(cut -d' ' -f1-3 /proc/loadavg) at start"
for r in $(seq 1 "$ROUNDS"); do
  for tag in A B; do
    bin=$A; [ $tag = B ] && bin=$B
    "$bin" finetune --config "$CFG" base_policy_path="$BASE" logdir="$OUT/$tag$r" train.n_train_itr="$ITRS" \
      train.val_freq=0 train.save_model_freq=100000 "$@" --quiet --no-plot >/dev/null
  done
done
python3 - "$OUT" "$FIRST" "$A" "$B" <<'PY'
import csv, glob, sys
out, first, names = sys.argv[1], int(sys.argv[2]), {"A": sys.argv[3], "B": sys.argv[4]}
stages = ["t_rollout", "t_advantage", "t_update", "t_critics", "t_total"]
best = {}
for tag in "AB":
    rows = [r for d in sorted(glob.glob(f"{out}/{tag}*")) for r in csv.DictReader(open(f"{d}/metrics.csv"))
            if int(r["itr"]) >= first]
    best[tag] = {s: min(float(r[s]) for r in rows) for s in stages}
    print(f"{tag} ({names[tag]}): " + ", ".join(f"{s[2:]} {best[tag][s]:.3f}" for s in stages) + " s")
print("B / A: " + ", ".join(f"{s[2:]} {best['B'][s] / best['A'][s]:.2f}" for s in stages if best["A"][s] > 0))
PY
echo "load $(cut -d' ' -f1-3 /proc/loadavg) at end"
