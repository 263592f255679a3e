#!/usr/bin/env bash
# The shipped Kitchen configs end to end at toy size, for Complete (env "kitchen") and Mixed
# (env "kitchen_mixed"): scripted demos, BC with configs/kitchen_V/pretrain.yaml, then two
# iterations each of ft_dppo.yaml and ft_dia.yaml (4 envs x 10 decisions) and `dia eval`.
# Asserts that the configs parse and run on Kitchen (29-dim obs, 4-dim actions), count the
# env steps they should, give finite critic losses (DIA: 10 Q heads), and write a final
# evaluation and a checkpoint `dia eval` loads.
# The demonstrators and these configs drive the floating gripper, so every run asks for
# `env.robot: gripper` (models/README.md "Kitchen on the arm").
# Usage: kitchen_cli.sh DIA_BINARY SOURCE_DIR
set -euo pipefail
dia=$1; src=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
for variant in complete mixed; do
  task=kitchen; [ $variant = mixed ] && task=kitchen_mixed
  cfg="$src/configs/kitchen_$variant"
  "$dia" demos --task kitchen --variant $variant --episodes 3 --out $variant.hdf5 > /dev/null
  "$dia" pretrain --config "$cfg/pretrain.yaml" -q train_dataset_path=$variant.hdf5 logdir=bc_$variant \
    train.n_epochs=3 train.lr_scheduler.first_cycle_steps=3 train.lr_scheduler.warmup_steps=1 \
    train.save_model_freq=0 "model.network.mlp_dims=[64,64,64]" > /dev/null 2> bc.err || { cat bc.err; exit 1; }
  for method in dppo dia; do
    run=${variant}_$method
    "$dia" finetune --config "$cfg/ft_$method.yaml" -q --no-plot logdir=$run \
      base_policy_path=bc_$variant/checkpoint/final.dia env.robot=gripper env.n_envs=4 train.n_steps=10 train.n_train_itr=2 \
      train.val_freq=2 train.n_eval_envs=2 train.save_model_freq=2 dia.q_update_epochs=2 > /dev/null 2> $run.err \
      || { cat $run.err; exit 1; }
    python3 - "$run" "$method" <<'PY'
import csv, json, math, sys
run, m = sys.argv[1], sys.argv[2]
rows = list(csv.DictReader(open(f"{run}/metrics.csv")))
assert len(rows) == 2, f"{run}: {len(rows)} rows"
assert int(rows[-1]["env_steps"]) == 2 * 4 * 10 * 4, rows[-1]["env_steps"]
keys = ["v_loss"] + (["q_loss", "vk_loss", "c_b"] if m == "dia" else [])
for k in keys:
    assert math.isfinite(float(rows[-1][k])), f"{run}: {k} = {rows[-1][k]}"
ev = json.load(open(f"{run}/final_eval.json"))
assert ev["episodes"] > 0 and 0 <= ev["mean_return"] <= 4, ev
print(f"{run}: 2 iterations, final eval return {ev['mean_return']:.2f}")
PY
    "$dia" eval --checkpoint "$run/checkpoint/policy_2.dia" --task $task --robot gripper --episodes 2 --deterministic > eval.txt
    grep -q "return" eval.txt || { cat eval.txt; echo "dia eval printed no return"; exit 1; }
    # The checkpoint's 29-dim observation does not fit another task.
    if "$dia" eval --checkpoint "$run/checkpoint/policy_2.dia" --task lift --episodes 1 > /dev/null 2>&1; then
      echo "a Kitchen checkpoint evaluated on Lift"; exit 1
    fi
  done
done
