#!/usr/bin/env bash
# The shipped Lift configs end to end at toy size: scripted demos, BC with
# configs/lift/pretrain.yaml, then two iterations each of configs/lift/ft_dppo.yaml and
# ft_dia.yaml (4 envs x 30 decisions) and `dia eval`. Asserts that the shipped configs
# parse and run on Lift (19-dim obs, 7-dim actions), count the env steps they should, give
# finite critic losses, and write a final evaluation and a checkpoint `dia eval` loads.
# Usage: lift_cli.sh DIA_BINARY SOURCE_DIR
set -euo pipefail
dia=$1; src=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
"$dia" demos --task lift --episodes 6 --out lift.hdf5 > /dev/null
"$dia" pretrain --config "$src/configs/lift/pretrain.yaml" -q train_dataset_path=lift.hdf5 logdir=bc \
  train.n_epochs=3 train.lr_scheduler.first_cycle_steps=3 train.lr_scheduler.warmup_steps=1 \
  train.save_model_freq=0 "model.network.mlp_dims=[64,64,64]" > /dev/null 2> bc.err || { cat bc.err; exit 1; }
for method in dppo dia; do
  "$dia" finetune --config "$src/configs/lift/ft_$method.yaml" -q --no-plot logdir=$method \
    base_policy_path=bc/checkpoint/final.dia env.n_envs=4 train.n_steps=30 train.n_train_itr=2 \
    train.n_critic_warmup_itr=1 train.val_freq=2 train.n_eval_envs=2 train.save_model_freq=2 > /dev/null 2> $method.err \
    || { cat $method.err; exit 1; }
  python3 - "$method" <<'PY'
import csv, json, math, sys
m = sys.argv[1]
rows = list(csv.DictReader(open(f"{m}/metrics.csv")))
assert len(rows) == 2, f"{m}: {len(rows)} rows"
assert int(rows[-1]["env_steps"]) == 2 * 4 * 30 * 4, rows[-1]["env_steps"]
keys = ["v_loss"] + (["q_loss", "vk_loss", "c_b"] if m == "dia" else [])
for k in keys:
    assert math.isfinite(float(rows[-1][k])), f"{m}: {k} = {rows[-1][k]}"
ev = json.load(open(f"{m}/final_eval.json"))
assert 0 <= ev["success_rate"] <= 1 and ev["episodes"] > 0, ev
t = ev.get("mean_time_to_first_success")  # over the successful episodes only
if ev["success_rate"] == 0:
    assert t is None or math.isnan(t), ev
else:
    assert t is not None and 0 < t <= 300, ev
print(f"{m}: 2 iterations, final eval return {ev['mean_return']:.2f}, success {ev['success_rate']:.2f}")
PY
  "$dia" eval --checkpoint "$method/checkpoint/policy_2.dia" --task lift --episodes 2 --deterministic > eval.txt
  grep -q "success" eval.txt || { cat eval.txt; echo "dia eval printed no success rate"; exit 1; }
  if grep -q "latched mode" eval.txt; then echo "Lift has no modes, yet dia eval counted some"; exit 1; fi
done
