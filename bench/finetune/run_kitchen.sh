#!/usr/bin/env bash
# The Kitchen study of issue 14 (docs/RESULTS.md, "Kitchen"): BC, DPPO and DIA on Mixed x
# SEEDS_MIXED, and on Complete and Partial x the first seed. Fine-tuning uses the shipped
# configs/kitchen_{mixed,complete,partial}/ft_{dppo,dia}.yaml unchanged: the paper's settings,
# 600 iterations, and DIA with the Q defaults frozen by the DIA issue. Overrides are only
# logdir, seed, base policy, thread counts and save_model_freq (checkpoints every 5
# iterations, so a stopped run loses little); none of them changes a run's numbers
# (FinetuneLoop.ThreadCountDoesNotChangeResults; the learning-rate schedules do not depend on
# train.n_train_itr, so iteration k of a stopped run is iteration k of the full one).
#
# BC (one policy per variant, shared by every method and seed, as in the paper): DPPO's own
# Kitchen pre-training (configs/kitchen_*/pretrain.yaml: 3000 epochs at lr 1e-3; ~2 h for
# Mixed or Partial on one core, resumable like everything here). An earlier protocol (BC after
# DPPO's robomimic recipe, 8000 epochs at lr 1e-4, with tuning arms and a pilot) lost its run
# directory with its machine; its figures are kept in docs/results/kitchen_protocol1.md.
#
# The study takes many sessions at the paper's length (in the first protocol's Mixed runs an
# iteration took ~51 s for DIA and ~35 s for DPPO, one core each, side by side: ~24 core-hours
# to bring all ten runs to iteration 200): it is resumable, and it goes in milestones. STOP_AT (default
# 200, fixed on 2026-12-17 before any Mixed or Partial run had started, for compute alone:
# 600 iterations of every run need ~10 sessions of 3 h, 200 ~4) pauses each fine-tuning run
# once it has saved iteration STOP_AT, so that every variant and seed reaches the milestone
# before any run goes past it; the milestone is the study's primary comparison, and
# STOP_AT=600 then continues every run to the paper's length. A paused run is the same run
# (the schedules do not depend on train.n_train_itr; resuming continues it exactly).
# Finished steps are kept (BC: checkpoint/final.dia; fine-tuning: final_eval.json;
# evaluations: eval_*.json, a run at the milestone evaluated as it pauses); an unfinished run
# continues with --resume. A session's machine does not outlive it: STAGE=archive copies the
# results and the BC's resume state into ARCHIVE (tracked in git), and STAGE=restore brings
# them back into OUT on the next machine (bench/finetune/study_archive.py says what is kept;
# a fine-tuning run below the milestone is not, and starts afresh).
# make_kitchen_results.py reports every run at the iterations it has reached, and compares
# methods only at an iteration both have reached.
#
# Usage: bench/finetune/run_kitchen.sh [BUILD_DIR]
# Environment: OUT=runs/kitchen  SEEDS_MIXED="42 43 44"  JOBS=2
#   BC_VARIANTS: the variants whose BC to make (default all three); a fine-tuning run of
#   another variant needs that variant's BC policy already in OUT.
#   ORDER: which runs first (default: Mixed seed 42 DPPO and DIA, then the other DIA runs,
#   Mixed, Partial, Complete, then the other DPPO runs in the same order).
#   STAGE=all|bc|snapshot|report|archive|restore|commands: snapshot evaluates every seed's DPPO
#   and DIA at the last iteration both have saved, then reports; archive and restore as above;
#   commands prints each step's command line with placeholders (<V> variant, <M> method,
#   <S> seed, <K> iteration), needing no build, for the report's "Commands".
#   ARCHIVE: the tracked copy (default bench/results/kitchen). FT_STATES=1: the archive also
#   keeps every unfinished fine-tuning run's latest resume pair (~29 MB per DIA run), with the
#   runs below the milestone, so that after a restore they continue instead of starting
#   afresh, and the runs at the milestone can go on to the final iteration.
#   STOP_AT: the milestone iteration (a multiple of 5, at most 600; default 200).
#   STUDY_COMMIT: the commit whose code makes every run (default: this study's, 7bfaeb2).
#   STOP_POLL_S (seconds between milestone checks, default 5) and REPORT=0 (no report at
#   the end) are for tests/finetune/kitchen_runner_cli.sh.
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${OUT:-runs/kitchen}
SEEDS_MIXED=${SEEDS_MIXED:-"42 43 44"}
N_ITR=600  # the shipped configs' train.n_train_itr (the paper's)
STOP_AT=${STOP_AT:-200}
if ! [[ "$STOP_AT" =~ ^[0-9]+$ ]] || [ $((STOP_AT % 5)) -ne 0 ] || [ "$STOP_AT" -lt 5 ] || [ "$STOP_AT" -gt "$N_ITR" ]; then
  echo "run_kitchen.sh: STOP_AT must be a multiple of 5 in [5, $N_ITR], got '$STOP_AT'" >&2
  exit 2
fi
first=${SEEDS_MIXED%% *}
STAGES="all bc snapshot report archive restore commands"
. bench/finetune/study_lib.sh "${1:-build}"  # DIA, JOBS, STAGE, one_thread, rev, log, provenance
# The code every run of the study is made with: a study spans sessions and machines, and its
# runs must not mix builds. A frozen build (BUILD/PROVENANCE) must name this commit; a checkout
# build must have the same trainer, runtime, models and Kitchen configs (committed or not). To change
# them mid-study is to start a new study: set a new STUDY_COMMIT and new runs.
STUDY_COMMIT=${STUDY_COMMIT:-7bfaeb2}
if [ "$STAGE" = all ] || [ "$STAGE" = bc ] || [ "$STAGE" = snapshot ]; then
  require_code "$STUDY_COMMIT" trainer runtime models include 'configs/kitchen_*'
fi
task_of() { [ "$1" = mixed ] && echo kitchen_mixed || echo kitchen; }

# Each step's `dia` arguments, built in one place (into ARGS) for the step that runs them and
# for STAGE=commands, which prints them for the report (make_kitchen_results.py "Commands").
demos_args() {  # variant dir
  ARGS=(demos --task kitchen --variant "$1" --out "$2/demos.hdf5" --seed 0)
}
pretrain_args() {  # variant dir
  ARGS=(pretrain --config "configs/kitchen_$1/pretrain.yaml" -q train_dataset_path="$2/demos.hdf5"
        logdir="$2/bc" train.save_model_freq=100)
}
resume_args() {  # pretrain|finetune run: a stopped run continues from its latest checkpoint
  ARGS=("$1" --resume "$2" -q)
}
finetune_args() {  # variant method seed run bc_checkpoint
  ARGS=(finetune --config "configs/kitchen_$1/ft_$2.yaml" -q --no-plot logdir="$4" seed="$3"
        base_policy_path="$5" train.save_model_freq=5 env.robot=gripper $one_thread)
}
# Exploring sampler (the fine-tuning's, min std 0.1), 100 episodes, seed 0 for every policy:
# return = subtasks completed, success_rate = full-task success (models/README.md "Kitchen");
# plus the completion-flow plot of the same 100 episodes. This study drives the floating
# gripper (env.robot / --robot gripper; models/README.md "Kitchen on the arm").
eval_args() {  # task checkpoint dir tag
  ARGS=(eval --checkpoint "$2" --task "$1" --robot gripper --episodes 100 --seed 0 --threads 1
        --json "$3/eval_$4.json.tmp" --flow-png "$3/flow_$4.png")
}
if [ "$STAGE" = commands ]; then  # <V> variant, <M> method, <S> seed, <K> iteration, <TASK> eval task
  for step in 'demos_args <V> $OUT/<V>' 'pretrain_args <V> $OUT/<V>' 'resume_args pretrain $OUT/<V>/bc' \
              'finetune_args <V> <M> <S> $OUT/<V>/<M>_s<S> $OUT/<V>/bc/checkpoint/final.dia' \
              'resume_args finetune $OUT/<V>/<M>_s<S>' \
              'eval_args <TASK> $OUT/<V>/<M>_s<S>/checkpoint/policy_<K>.dia $OUT/<V>/<M>_s<S> itr<K>'; do
    $step  # single-quoted above: $OUT stays literal
    echo "dia ${ARGS[*]}"
  done
  exit 0
fi

bc_one() {  # variant
  local v=$1 d="$OUT/$1"
  mkdir -p "$d"
  demos_args "$v" "$d"
  [ -f "$d/demos.hdf5" ] || "$DIA" "${ARGS[@]}" > "$d/demos.txt"
  # The demonstrations' own completion flow (replayed in the env), for the flow figure.
  [ -f "$d/flow_demos.png" ] || "$DIA" plot-flow --dataset "$d/demos.hdf5" --out "$d/flow_demos.png" \
    --title "$v demonstrations" > "$d/flow_demos.txt"
  if [ ! -f "$d/bc/checkpoint/final.dia" ]; then
    if [ -f "$d/bc/checkpoint/latest" ]; then
      resume_args pretrain "$d/bc"
      "$DIA" "${ARGS[@]}" >> "$d/bc.log" 2>&1
    else
      rm -rf "$d/bc"; provenance "$d/bc"
      pretrain_args "$v" "$d"
      "$DIA" "${ARGS[@]}" > "$d/bc.log" 2>&1
    fi
    log "$d/bc done"
  fi
  evaluate "$v" "$d/bc/checkpoint/final.dia" "$d/bc" final
}

BC_VARIANTS=${BC_VARIANTS:-mixed complete partial}
# One BC as a pool job; a failure leaves OUT/V/bc.failed for the fine-tuning runs waiting on it.
bc_job() {  # variant
  local pid
  bc_one "$1" &
  pid=$!
  wait "$pid" || { log "$OUT/$1/bc failed"; touch "$OUT/$1/bc.failed"; return 1; }
}
wait_for_bc() {  # variant
  while [ ! -f "$OUT/$1/bc/checkpoint/final.dia" ]; do
    if [ -f "$OUT/$1/bc.failed" ] || [[ " $BC_VARIANTS " != *" $1 "* ]]; then
      log "$OUT/$1: no BC policy (its BC failed, or BC_VARIANTS does not make it)"
      return 1
    fi
    sleep "${STOP_POLL_S:-5}"
  done
}

evaluate() {  # variant checkpoint dir tag
  [ -f "$3/eval_$4.json" ] && return 0
  eval_args "$(task_of "$1")" "$2" "$3" "$4"
  "$DIA" "${ARGS[@]}" > "$3/eval_$4.txt"
  mv "$3/eval_$4.json.tmp" "$3/eval_$4.json"
}

# The last iteration a run has saved (0 if none).
saved_itr() { [ -f "$1/checkpoint/latest" ] && cat "$1/checkpoint/latest" || echo 0; }
ft_one() {  # variant method seed
  local v=$1 m=$2 s=$3
  local run="$OUT/$v/${m}_s$s" pid stopped=0
  if [ ! -f "$run/final_eval.json" ]; then
    if [ "$STOP_AT" -lt "$N_ITR" ] && [ "$(saved_itr "$run")" -ge "$STOP_AT" ]; then  # at the milestone
      milestone_eval "$v" "$run"
      return 0
    fi
    if [ -f "$run/checkpoint/latest" ]; then
      resume_args finetune "$run"
      "$DIA" "${ARGS[@]}" >> "$run.log" 2>&1 &
    else
      wait_for_bc "$v" || return 1
      rm -rf "$run"; provenance "$run"
      finetune_args "$v" "$m" "$s" "$run" "$OUT/$v/bc/checkpoint/final.dia"
      "$DIA" "${ARGS[@]}" > "$run.log" 2>&1 &
    fi
    pid=$!
    # Pause at the milestone: its checkpoint is written atomically before the next
    # iteration starts, so stopping the process then loses only that iteration's start.
    while kill -0 "$pid" 2>/dev/null; do
      if [ "$STOP_AT" -lt "$N_ITR" ] && [ "$(saved_itr "$run")" -ge "$STOP_AT" ]; then
        kill -TERM "$pid" 2>/dev/null || true
        stopped=1
        break
      fi
      sleep "${STOP_POLL_S:-5}"
    done
    if [ "$stopped" = 1 ]; then
      wait "$pid" || true  # its exit status is the TERM's
      log "$run paused at iteration $(saved_itr "$run") (STOP_AT $STOP_AT)"
      milestone_eval "$v" "$run"
      return 0
    fi
    wait "$pid" || { log "$run failed"; return 1; }
    log "$run done"
  fi
  evaluate "$v" "$run/checkpoint/policy_$N_ITR.dia" "$run" final
}

# A run at the milestone is evaluated there while its checkpoint is on this machine (the
# archive does not keep fine-tuning checkpoints).
milestone_eval() {  # variant run
  local p="$2/checkpoint/policy_$STOP_AT.dia"
  [ -f "$p" ] && evaluate "$1" "$p" "$2" "itr$STOP_AT"
  return 0
}

# A stopped study (the session ended) is compared where both methods of a seed have got to:
# the last iteration both have saved (a multiple of 5), evaluated as above (tag itrK).
snapshot() {  # variant seed
  local v=$1 s=$2 k=$N_ITR m l
  for m in dppo dia; do
    [ -f "$OUT/$v/${m}_s$s/checkpoint/latest" ] || return 0
    l=$(cat "$OUT/$v/${m}_s$s/checkpoint/latest")
    [ "$l" -lt "$k" ] && k=$l
  done
  for m in dppo dia; do  # a restored run has its evaluations but not its checkpoints
    [ -f "$OUT/$v/${m}_s$s/eval_itr$k.json" ] || [ -f "$OUT/$v/${m}_s$s/checkpoint/policy_$k.dia" ] || return 0
  done
  for m in dppo dia; do
    evaluate "$v" "$OUT/$v/${m}_s$s/checkpoint/policy_$k.dia" "$OUT/$v/${m}_s$s" "itr$k"
  done
}

pool() { while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do sleep 1; done; }

if [ "$STAGE" = all ] || [ "$STAGE" = bc ]; then
  log "start commit $rev"
  # BC and fine-tuning share the pool: a variant's fine-tuning starts once its own BC is done
  # (wait_for_bc), not once every BC is.
  for v in $BC_VARIANTS; do rm -f "$OUT/$v/bc.failed"; pool; bc_job "$v" & done
  [ "$STAGE" = bc ] && wait
  if [ "$STAGE" = all ]; then
    # After the first Mixed pair, longest first (a DIA run took ~1.5x a DPPO run's time on Mixed
    # and ~2.7x on Complete in the first protocol), so that the last runs of a milestone are
    # short ones and no core idles for long at its end.
    others=${SEEDS_MIXED#"$first"}
    ORDER=${ORDER:-"mixed:dppo:$first mixed:dia:$first $(for s in $others; do echo "mixed:dia:$s"; done)
      partial:dia:$first complete:dia:$first $(for s in $others; do echo "mixed:dppo:$s"; done)
      partial:dppo:$first complete:dppo:$first"}
    for r in $ORDER; do
      IFS=: read -r v m s <<< "$r"
      pool; ft_one "$v" "$m" "$s" &
    done
    wait
  fi
fi
if [ "$STAGE" = snapshot ]; then
  for v in mixed complete partial; do
    for s in $([ "$v" = mixed ] && echo "$SEEDS_MIXED" || echo "$first"); do pool; snapshot "$v" "$s" & done
  done
  wait
fi
ARCHIVE=${ARCHIVE:-bench/results/kitchen}
if [ "$STAGE" = archive ]; then
  python3 bench/finetune/study_archive.py archive "$OUT" "$ARCHIVE" --milestone "$STOP_AT" \
    $([ "${FT_STATES:-0}" = 1 ] && echo --finetune-states)
  exit 0
fi
if [ "$STAGE" = restore ]; then
  python3 bench/finetune/study_archive.py restore "$ARCHIVE" "$OUT"
  exit 0
fi
[ "${REPORT:-1}" = 0 ] && exit 0
python3 bench/finetune/make_kitchen_results.py "$OUT" "$SEEDS_MIXED" > docs/results/kitchen.md.tmp
mv docs/results/kitchen.md.tmp docs/results/kitchen.md
echo "wrote docs/results/kitchen.md"
