#!/usr/bin/env bash
# The parity test of issue 16: the same config, seed and base policy trained by `dia
# finetune` and by a C program driving Avoid through include/dia_train.h
# (parity_avoid.c) give identical metric rows, every column but the wall times.
#   parity_cli.sh DIA PARITY_AVOID MAKE_TOY_POLICY CONFIG.yaml reset|noreset
set -euo pipefail
dia=$1 parity=$2 make_policy=$3 config=$4 variant=$5
tmp=$(mktemp -d "${TMPDIR:-/tmp}/dia-parity.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
fail() { echo "parity_cli: FAIL: $*" >&2; exit 1; }

"$make_policy" "$tmp/base.dia" --seed 4 || fail "make_toy_policy"
ov=() flag=()
if [ "$variant" = noreset ]; then
  # Episodes straddle iterations: the caller continues its envs, the trainer its bookkeeping.
  ov=(env.reset_at_iteration=false env.max_episode_steps=14)
  flag=(--no-reset-at-iteration)
fi
# The effective config both runs use (overrides folded in), so the C program reads the same.
"$dia" finetune --config "$config" -q --no-plot base_policy_path="$tmp/base.dia" logdir="$tmp/cli" "${ov[@]}" \
  >"$tmp/cli.log" 2>&1 || { cat "$tmp/cli.log"; fail "dia finetune"; }
n_envs=$(sed -n 's/^  n_envs: *//p' "$tmp/cli/config.yaml" | head -1)
[ -n "$n_envs" ] || fail "no env.n_envs in the CLI's effective config"
"$parity" "$tmp/cli/config.yaml" "$tmp/base.dia" "$tmp/abi" "$n_envs" "${flag[@]}" >"$tmp/abi.log" 2>&1 ||
  { cat "$tmp/abi.log"; fail "parity_avoid"; }
cat "$tmp/abi.log"

# Every column but the wall times (named t_*), chosen by the header's names, not positions.
untimed() {
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) keep[i] = ($i !~ /^t_/); n = NF }
           { out = ""; for (i = 1; i <= n; i++) if (keep[i]) out = out (out == "" ? "" : ",") $i; print out }' "$1"
}
head -1 "$tmp/cli/metrics.csv" | grep -q '\bt_rollout\b' || fail "no t_rollout column: $(head -1 "$tmp/cli/metrics.csv")"
untimed "$tmp/cli/metrics.csv" >"$tmp/cli.rows"
untimed "$tmp/abi/metrics.csv" >"$tmp/abi.rows"
head -1 "$tmp/cli.rows" | grep -q q_return_corr || fail "the untimed columns lost q_return_corr"
rows=$(($(wc -l <"$tmp/cli.rows") - 1))
[ "$rows" -ge 2 ] || fail "the CLI wrote $rows rows"
diff "$tmp/cli.rows" "$tmp/abi.rows" >&2 || fail "metric rows differ between dia finetune and the C ABI loop"
# Episodes finished inside the iterations, so the train_* columns were exercised.
awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "train_episodes") c = i; next }
         !c || $c == 0 { bad = 1 } END { exit bad || !c }' "$tmp/cli.rows" || fail "an iteration finished no episode"
# The checkpoints hold the same networks: the final policies act identically.
last=$(cat "$tmp/cli/checkpoint/latest")
for run in cli abi; do
  "$dia" eval --checkpoint "$tmp/$run/checkpoint/policy_$last.dia" --task avoid --episodes 2 --seed 1 \
    --deterministic --threads 1 --json "$tmp/$run.eval.json" >/dev/null 2>&1 || fail "dia eval of the $run checkpoint"
done
cmp -s <(grep -v time "$tmp/cli.eval.json") <(grep -v time "$tmp/abi.eval.json") ||
  fail "the final checkpoints evaluate differently: $(cat "$tmp/cli.eval.json") vs $(cat "$tmp/abi.eval.json")"
# The other way round: a run `dia finetune` started (2 of the 3 iterations, then its
# config.yaml asks for 3) continues through dia_trainer_resume, its third row the
# uninterrupted CLI run's (fresh envs: with reset_at_iteration they are reset anyway).
if [ "$variant" = reset ]; then
  "$dia" finetune --config "$config" -q --no-plot base_policy_path="$tmp/base.dia" logdir="$tmp/cli2" \
    train.n_train_itr=2 >"$tmp/cli2.log" 2>&1 || { cat "$tmp/cli2.log"; fail "dia finetune (2 iterations)"; }
  grep -q '^  n_train_itr: 2$' "$tmp/cli2/config.yaml" || fail "no train.n_train_itr: 2 in the CLI's config.yaml"
  sed -i 's/^  n_train_itr: 2$/  n_train_itr: 3/' "$tmp/cli2/config.yaml"
  "$parity" --resume "$tmp/cli2" >"$tmp/resume_abi.log" 2>&1 || { cat "$tmp/resume_abi.log"; fail "parity_avoid --resume"; }
  untimed "$tmp/cli2/metrics.csv" >"$tmp/cli2.rows"
  diff "$tmp/cli.rows" "$tmp/cli2.rows" >&2 || fail "a CLI run resumed through the C ABI differs from the uninterrupted run"
fi
# A run trained through the ABI has no built-in env state: `dia finetune --resume` refuses
# it, naming the call that resumes it.
if "$dia" finetune --resume "$tmp/abi" -q --no-plot >"$tmp/resume.log" 2>&1; then
  fail "dia finetune --resume accepted a run trained through the C ABI"
fi
grep -q dia_trainer_resume "$tmp/resume.log" || fail "the refusal does not name dia_trainer_resume: $(cat "$tmp/resume.log")"
echo "parity_cli: $rows metric rows identical ($variant)"
