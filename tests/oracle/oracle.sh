#!/usr/bin/env bash
# The authors' DIA update against the numpy oracle (check_dump.py): two iterations of the
# demo config dumped, the critics evaluated from their weights and every derived array
# recomputed, with the TD inner deltas and with the noise control;
# then a dump with one advantage changed must be refused (the oracle can fail).
set -euo pipefail
py="$1"; dia="$2"; src="$3"; work="$4"
rm -rf "$work"; mkdir -p "$work"
for variant in td noise; do
  "$py" "$src/tests/oracle/check_dump.py" "$work/dump_$variant" --run "$dia" "$src/configs/demo/ft_dia.yaml" \
    logdir="$work/run_$variant" bootstrap.pretrain_config="$src/configs/demo/pretrain.yaml" \
    train.n_train_itr=2 train.val_freq=0 dia.inner_deltas=$variant
done
f="$work/dump_td/itr_1/advantages.f32"
"$py" - "$f" <<'PY'
import sys, numpy as np
a = np.fromfile(sys.argv[1], dtype="<f4"); a[17] += 0.01; a.tofile(sys.argv[1])
PY
if "$py" "$src/tests/oracle/check_dump.py" "$work/dump_td" > "$work/bad.txt"; then
  echo "the oracle accepted a changed advantage"; exit 1
fi
grep -q "advantages" "$work/bad.txt" || { cat "$work/bad.txt"; exit 1; }
echo "oracle: both variants agree; a changed advantage is caught"
