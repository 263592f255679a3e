#!/usr/bin/env bash
# The reviewer's diagnostics on the finished DIA runs of the authors'-recipe Avoid study
# (docs/FINETUNE.md, "The inner-value probe" and "Gradient directions"): for each run, at
# the iterations the study saved (train.save_model_itrs 5-9) and the final one,
#   D1  dia probe --within-state 200 --chains 64  (the within-state variance shares)
#   D2  dia gradients                             (gradient cosines, split-half self-cosines)
# into OUT/diag/<variant>_<run>_itr<i>.{d1,d2}.txt. Finished files are kept (resumable).
# Usage: bench/finetune/diagnostics_authors.sh [BUILD_DIR]   (OUT=runs/study_authors VARIANTS="m1")
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${OUT:-runs/study_authors}
VARIANTS=${VARIANTS:-m1}
ITRS=${ITRS:-"5 6 7 8 9 51"}
DIA="$(cd "${1:-build}" && pwd)/bin/dia"
export LD_LIBRARY_PATH="$(dirname "$(dirname "$DIA")")/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
mkdir -p "$OUT/diag"
for v in $VARIANTS; do
  for run in "$OUT/avoid_$v"/dia_s*/ "$OUT/avoid_$v"/noise_s*/; do
    [ -f "$run/final_eval.json" ] || continue  # finished runs only (a running one holds its lock)
    name="${v}_$(basename "$run")"
    for i in $ITRS; do
      ck="$run/checkpoint/policy_$i.dia"
      [ -f "$ck" ] || continue
      d1="$OUT/diag/${name}_itr$i.d1.txt" d2="$OUT/diag/${name}_itr$i.d2.txt"
      if [ ! -f "$d1" ]; then
        "$DIA" probe --checkpoint "$ck" --task avoid --within-state 200 --chains 64 --seed 0 > "$d1.tmp"
        mv "$d1.tmp" "$d1"
      fi
      if [ ! -f "$d2" ]; then
        "$DIA" gradients --run "$run" --iteration "$i" > "$d2.tmp"
        mv "$d2.tmp" "$d2"
      fi
    done
  done
done
echo "diagnostics in $OUT/diag"
