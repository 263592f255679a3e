#!/usr/bin/env bash
# `dia probe` on a short DIA run's checkpoint (SPEC 7: the inner-value probe must be
# reproducible from a saved checkpoint). Checks: two invocations print the same figures;
# the per-chain CSV has every chain and every V_k; with --shared-latent the V_0 gap is
# exactly zero (all chains share the position-0 latent) while the chains diverge after it;
# --within-state prints reproducible shares in [0, 1]; `dia gradients` reproducible cosines
# without writing the run; a checkpoint without DIA critics is
# refused. Usage: probe_cli.sh DIA_BINARY SOURCE_DIR
set -euo pipefail
dia=$1; src=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
"$dia" finetune --config "$src/configs/demo/ft_dia.yaml" -q --no-plot \
  "bootstrap.pretrain_config=$src/configs/demo/pretrain.yaml" bootstrap.demos_episodes=20 \
  train.n_train_itr=2 train.val_freq=0 env.n_envs=8 train.batch_size=100 logdir=run > /dev/null 2> ft.err \
  || { cat ft.err; exit 1; }
ck=run/checkpoint/policy_2.dia
probe=(probe --checkpoint "$ck" --task avoid --states 0,3 --chains 16 --shared-latent 3 --shared-chains 200)
"$dia" "${probe[@]}" --csv chains.csv > a.txt
"$dia" "${probe[@]}" > b.txt
cat a.txt
cmp a.txt b.txt || { echo "probe output is not reproducible"; exit 1; }
# K_ft = 5 in the demo config: t, chain, V_0..V_5.
[ "$(wc -l < chains.csv)" -eq 33 ] || { echo "expected 32 chain rows"; exit 1; }
[ "$(head -1 chains.csv)" = "t,chain,V_0,V_1,V_2,V_3,V_4,V_5" ] || { echo "bad CSV header"; exit 1; }
grep -Eq '^V_0 +[-+][0-9.]+ +[-+][0-9.]+ +[-+]0\.0000$' a.txt || { echo "V_0 differs across a shared latent"; exit 1; }
grep -Eq '^V_4 +[-+][0-9.]+ +[-+][0-9.]+ +[-+]0\.0000$' a.txt && { echo "chains did not diverge after the shared latent"; exit 1; }
# The within-state variance shares (D1): reproducible, every row a share in [0, 1], and this
# run (the authors' recipe) reads V_K from the V_k network.
"$dia" probe --checkpoint "$ck" --task avoid --within-state 12 --chains 8 > w1.txt
"$dia" probe --checkpoint "$ck" --task avoid --within-state 12 --chains 8 > w2.txt
cat w1.txt
cmp w1.txt w2.txt || { echo "--within-state is not reproducible"; exit 1; }
grep -q "12 states x 8 chains" w1.txt && grep -q "V_k network (authors' recipe)" w1.txt || { echo "bad header"; exit 1; }
[ "$(grep -cE '^(Qhat|delta|A_in)' w1.txt)" -eq 8 ] || { echo "expected Qhat, delta, A_in pooled and 5 A_in rows"; exit 1; }
awk '/^(Qhat|delta|A_in)/ { s = $NF; if (s < 0 || s > 1) bad = 1 } END { exit bad }' w1.txt || { echo "a share outside [0, 1]"; exit 1; }
# The gradient directions (D2): reproducible, cosines in [-1, 1], the run directory untouched,
# an iteration without a checkpoint refused.
before=$(find run -type f ! -name .lock -newer "$ck" | sort; md5sum run/metrics.csv run/checkpoint/latest)
"$dia" gradients --run run > g1.txt
"$dia" gradients --run run > g2.txt
cat g1.txt
cmp g1.txt g2.txt || { echo "dia gradients is not reproducible"; exit 1; }
[ "$before" = "$(find run -type f ! -name .lock -newer "$ck" | sort; md5sum run/metrics.csv run/checkpoint/latest)" ] \
  || { echo "dia gradients changed the run directory"; exit 1; }
awk '{ for (i = 4; i <= 12; i += 2) if ($i < -1 || $i > 1) bad = 1 } END { exit bad }' g1.txt \
  || { echo "a cosine outside [-1, 1]"; exit 1; }
if "$dia" gradients --run run --iteration 1 > g3.txt 2>&1; then echo "iteration 1 has no checkpoint"; exit 1; fi
grep -q "no checkpoint of iteration 1" g3.txt || { cat g3.txt; exit 1; }
if "$dia" probe --checkpoint run/bootstrap/pretrain/checkpoint/final.dia > c.txt 2>&1; then
  echo "a BC checkpoint was accepted"; exit 1
fi
grep -q "no DIA critics" c.txt || { cat c.txt; echo "unclear error for a BC checkpoint"; exit 1; }
echo "probe reproducible, shared latent verified"
