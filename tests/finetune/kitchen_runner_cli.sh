#!/usr/bin/env bash
# bench/finetune/run_kitchen.sh's milestones (STOP_AT) with a stand-in for dia: a script whose
# `finetune` saves checkpoint/latest every 5 one-second "iterations" (atomically, as dia does)
# and records how it was started. Asserts that every run pauses at the milestone and no later,
# that a rerun at the same milestone starts nothing, that a higher milestone resumes each run
# (--resume) from where it paused, that a run is evaluated as it pauses, that a bad STOP_AT and
# a build of another commit than STUDY_COMMIT are refused, that what the runner runs is what its
# STAGE=commands prints (the report's "Commands"), and that no stand-in process is left running.
# Then STAGE=archive and STAGE=restore (bench/finetune/study_archive.py): what the archive keeps
# and leaves out, that it is replaced whole, and that a study restored on a "new machine" starts
# nothing again. Last, that a variant's fine-tuning starts once its own BC is
# done, not every BC.
# Usage: kitchen_runner_cli.sh SOURCE_DIR
set -euo pipefail
src=$1
work=$(mktemp -d)
trap 'pkill -f "$work/build/bin/dia" 2>/dev/null || true; rm -rf "$work"' EXIT
mkdir -p "$work/build/bin" "$work/build/lib"
cat > "$work/build/bin/dia" <<'EOF'
#!/usr/bin/env bash
echo "dia $*" >> "$DIA_CALLS"
cmd=$1; shift
case $cmd in
  finetune)
    if [ "$1" = --resume ]; then run=$2; else
      for a in "$@"; do case $a in logdir=*) run=${a#logdir=};; esac; done
      mkdir -p "$run/checkpoint"; echo 0 > "$run/checkpoint/latest"; echo "seed: 42" > "$run/config.yaml"
    fi
    echo "$cmd $*" >> "$run/starts.txt"
    date +%s.%N >> "$run/started_at"
    for a in "$@"; do case $a in base_policy_path=*) [ -f "${a#base_policy_path=}" ] || echo "$run" >> "$run/../no_bc.txt";; esac; done
    i=$(cat "$run/checkpoint/latest")
    while [ "$i" -lt 600 ]; do
      sleep 1; i=$((i + 1))
      if [ $((i % 5)) = 0 ]; then
        touch "$run/checkpoint/policy_$i.dia" "$run/checkpoint/state_$i.bin"
        echo "{\"itr\": $i}" >> "$run/metrics.jsonl"
        echo $i > "$run/checkpoint/latest.tmp" && mv "$run/checkpoint/latest.tmp" "$run/checkpoint/latest"
      fi
    done
    echo '{}' > "$run/final_eval.json";;
  pretrain)  # a BC of 1 s (Mixed) or 6 s (Partial)
    for a in "$@"; do case $a in logdir=*) run=${a#logdir=};; train_dataset_path=*) data=${a#train_dataset_path=};; esac; done
    case $data in *partial*) sleep 6;; *) sleep 1;; esac
    mkdir -p "$run/checkpoint" && touch "$run/checkpoint/final.dia" && date +%s.%N > "$run/done_at";;
  eval)
    while [ $# -gt 0 ]; do
      case $1 in --json) json=$2;; --flow-png) png=$2;; --checkpoint) ck=$2;; esac; shift
    done
    [ -f "$ck" ] || { echo "stand-in dia eval: no $ck" >&2; exit 1; }
    echo '{}' > "$json"; touch "$png";;
  *) echo "stand-in dia: $cmd is not part of this test" >&2; exit 1;;
esac
EOF
chmod +x "$work/build/bin/dia"
echo "built from 0000000 (the test's stand-in)" > "$work/build/PROVENANCE"  # the runner's rev, without git
export STUDY_COMMIT=0000000  # the stand-in build's
export DIA_CALLS=$work/calls.txt  # every command the runner gives the stand-in
out=$work/out
mkdir -p "$out/complete/bc/checkpoint"
touch "$out/complete/demos.hdf5" "$out/complete/flow_demos.png" "$out/complete/bc/checkpoint/final.dia"
echo "seed: 42" > "$out/complete/bc/config.yaml"
echo '{}' > "$out/complete/bc/eval_final.json"

runner() {  # STOP_AT
  OUT=$out STOP_AT=$1 STOP_POLL_S=0.2 REPORT=0 BC_VARIANTS=complete \
    ORDER="complete:dppo:42 complete:dia:42" bash "$src/bench/finetune/run_kitchen.sh" "$work/build"
}
fail() { echo "FAIL: $*" >&2; exit 1; }
latest() { cat "$out/complete/$1_s42/checkpoint/latest"; }

runner 5
for m in dppo dia; do
  [ "$(latest $m)" = 5 ] || fail "$m paused at $(latest $m), not at the milestone 5"
  grep -q "complete/${m}_s42 paused at iteration 5 (STOP_AT 5)" "$out/study.log" || fail "no pause logged for $m"
  [ -f "$out/complete/${m}_s42/eval_itr5.json" ] || fail "$m was not evaluated at the milestone"
  [ ! -f "$out/complete/${m}_s42/final_eval.json" ] || fail "$m ran to the end"
done

start=$(date +%s)
runner 5
[ $(($(date +%s) - start)) -le 5 ] || fail "a rerun at the same milestone took $(($(date +%s) - start)) s"
for m in dppo dia; do
  [ "$(wc -l < "$out/complete/${m}_s42/starts.txt")" = 1 ] || fail "a rerun at the same milestone started $m again"
done

runner 10
for m in dppo dia; do
  [ "$(latest $m)" = 10 ] || fail "$m paused at $(latest $m), not at the milestone 10"
  tail -1 "$out/complete/${m}_s42/starts.txt" | grep -q -- "--resume" || fail "$m was not resumed"
  [ -f "$out/complete/${m}_s42/eval_itr10.json" ] || fail "$m was not evaluated at the milestone 10"
done

# What the runner ran is what its STAGE=commands prints (the report's "Commands"), with the
# placeholders filled in: a fresh start, a resume and an evaluation of each run.
STAGE=commands bash "$src/bench/finetune/run_kitchen.sh" > "$work/commands.txt"
ran() {  # the step's line of STAGE=commands (grep pattern), method, iteration
  local line
  line=$(grep -- "$1" "$work/commands.txt") || fail "STAGE=commands printed no line matching $1"
  line=$(sed -e "s|<V>|complete|g; s|<M>|$2|g; s|<S>|42|g; s|<K>|$3|g; s|<TASK>|kitchen|g" \
    -e "s|\$OUT|$out|g" <<< "$line")
  grep -qxF -- "$line" "$DIA_CALLS" || fail "the runner did not run the printed command: $line"
}
for m in dppo dia; do
  ran '^dia finetune --config' $m 0
  ran '^dia finetune --resume' $m 0
  ran '^dia eval ' $m 5
  ran '^dia eval ' $m 10
done

if STUDY_COMMIT=1111111 runner 5 2> "$work/bad.err"; then fail "a build of another commit was accepted"; fi
grep -q "the build is of 0000000, the study's runs are of 1111111" "$work/bad.err" || fail "no clear message for another build: $(cat "$work/bad.err")"
if runner 7 2> "$work/bad.err"; then fail "STOP_AT=7 was accepted"; fi
grep -q "STOP_AT must be a multiple of 5" "$work/bad.err" || fail "no clear message for STOP_AT=7: $(cat "$work/bad.err")"

# The archive. Beside the two runs at the milestone: a BC still training (its latest resume
# pair is kept, an older one is not) and a DIA run below the milestone (left out, log too).
mkdir -p "$out/mixed/bc/checkpoint" "$out/mixed/dia_s42/checkpoint"
echo "seed: 42" > "$out/mixed/bc/config.yaml"
touch "$out/mixed/demos.hdf5" "$out/mixed/bc/checkpoint/"{state_100.dia,bc_state_100.bin,state_0.dia,bc_state_0.bin}
echo 100 > "$out/mixed/bc/checkpoint/latest"
echo 5 > "$out/mixed/dia_s42/checkpoint/latest"
echo '{"itr": 5}' > "$out/mixed/dia_s42/metrics.jsonl"
touch "$out/mixed/dia_s42.log" "$out/mixed/dia_s42/checkpoint/policy_5.dia"
arch=$work/archive
archive() { OUT=$out STAGE=archive ARCHIVE=$arch STOP_AT=10 bash "$src/bench/finetune/run_kitchen.sh" "$work/build"; }
archive > "$work/archive.out"
grep -q "left out mixed/dia_s42" "$work/archive.out" || fail "archive did not say it left out mixed/dia_s42"
for f in complete/bc/checkpoint/final.dia complete/bc/config.yaml complete/bc/eval_final.json \
    complete/flow_demos.png mixed/bc/checkpoint/latest mixed/bc/checkpoint/state_100.dia \
    mixed/bc/checkpoint/bc_state_100.bin study.log provenance.txt; do
  [ -f "$arch/$f" ] || fail "the archive lacks $f"
done
for m in dppo dia; do
  for f in config.yaml metrics.jsonl eval_itr10.json checkpoint/latest; do
    [ -f "$arch/complete/${m}_s42/$f" ] || fail "the archive lacks complete/${m}_s42/$f"
  done
  [ "$(cat "$arch/complete/${m}_s42/checkpoint/latest")" = 10 ] || fail "archived latest of $m is not 10"
done
left=$(cd "$arch" && find . -name '*.hdf5' -o -name 'policy_*' -o -name 'state_*.bin' -o -name '*_0.*' -o -path '*mixed/dia_s42*')
[ -z "$left" ] || fail "the archive keeps what it should leave out: $left"
# FT_STATES=1: the run below the milestone is kept, with its latest resume pair only, and
# the runs at the milestone keep theirs, so that they can go on to the final iteration.
touch "$out/mixed/dia_s42/checkpoint/state_5.bin" "$out/mixed/dia_s42/checkpoint/"{policy,state}_0.{dia,bin}
OUT=$out STAGE=archive ARCHIVE=$work/archive_ft STOP_AT=10 FT_STATES=1 \
  bash "$src/bench/finetune/run_kitchen.sh" "$work/build" > "$work/archive_ft.out"
for f in latest policy_5.dia state_5.bin; do
  [ -f "$work/archive_ft/mixed/dia_s42/checkpoint/$f" ] || fail "FT_STATES=1: the archive lacks mixed/dia_s42/checkpoint/$f"
done
[ -f "$work/archive_ft/mixed/dia_s42.log" ] || fail "FT_STATES=1: the archive lacks the run's log"
for m in dppo dia; do
  for f in policy_10.dia state_10.bin; do
    [ -f "$work/archive_ft/complete/${m}_s42/checkpoint/$f" ] || fail "FT_STATES=1: the archive lacks complete/${m}_s42/checkpoint/$f"
  done
done
[ -z "$(find "$work/archive_ft" -name '*_0.*')" ] || fail "FT_STATES=1: the archive keeps an older checkpoint"
touch "$arch/stale_file"
archive > /dev/null
[ ! -e "$arch/stale_file" ] && [ ! -e "$arch.tmp" ] && [ ! -e "$arch.old" ] || fail "the archive was not replaced whole"

# A new machine: restore into an empty OUT (the datasets made again), rerun at the milestone.
out2=$work/out2
mkdir -p "$out2/complete"
echo "kept" > "$out2/study.log"
OUT=$out2 STAGE=restore ARCHIVE=$arch bash "$src/bench/finetune/run_kitchen.sh" "$work/build" > "$work/restore.out"
grep -q "restored" "$work/restore.out" || fail "restore said nothing"
[ "$(cat "$out2/study.log")" = kept ] || fail "restore overwrote a file OUT already had"
[ -f "$out2/mixed/bc/checkpoint/bc_state_100.bin" ] || fail "restore did not bring back the BC's resume state"
touch "$out2/complete/demos.hdf5"
OUT=$out2 STOP_AT=10 STOP_POLL_S=0.2 REPORT=0 BC_VARIANTS=complete \
  ORDER="complete:dppo:42 complete:dia:42" bash "$src/bench/finetune/run_kitchen.sh" "$work/build"
for m in dppo dia; do
  [ "$(wc -l < "$out2/complete/${m}_s42/starts.txt")" = 2 ] || fail "the restored study started $m again"
done
# A snapshot of the restored study: the evaluations are there, the checkpoints are not. Mixed
# seed 42: DPPO restored at the milestone, DIA under way here at 5; no DPPO policy_5 to evaluate.
mkdir -p "$out2/mixed/dppo_s42/checkpoint" "$out2/mixed/dia_s42/checkpoint"
echo 10 > "$out2/mixed/dppo_s42/checkpoint/latest"; echo '{}' > "$out2/mixed/dppo_s42/eval_itr10.json"
echo 5 > "$out2/mixed/dia_s42/checkpoint/latest"; touch "$out2/mixed/dia_s42/checkpoint/policy_5.dia"
OUT=$out2 STAGE=snapshot REPORT=0 SEEDS_MIXED=42 bash "$src/bench/finetune/run_kitchen.sh" "$work/build" 2> "$work/snap.err"
[ ! -s "$work/snap.err" ] || fail "a snapshot of the restored study complained: $(cat "$work/snap.err")"
if OUT=$out2 STAGE=restore ARCHIVE=$work/nothing bash "$src/bench/finetune/run_kitchen.sh" "$work/build" 2> "$work/bad.err"; then
  fail "restore from a missing archive succeeded"
fi
grep -q "no such archive" "$work/bad.err" || fail "no clear message for a missing archive: $(cat "$work/bad.err")"

# BC and fine-tuning share the pool: Mixed's fine-tuning starts when Mixed's BC (1 s) is done,
# not when Partial's (6 s) is; a run whose variant has no BC fails without waiting.
out3=$work/out3
for v in mixed partial; do mkdir -p "$out3/$v"; touch "$out3/$v/demos.hdf5" "$out3/$v/flow_demos.png"; done
OUT=$out3 STOP_AT=5 STOP_POLL_S=0.2 REPORT=0 BC_VARIANTS="mixed partial" JOBS=2 \
  ORDER="mixed:dppo:42 complete:dppo:42" bash "$src/bench/finetune/run_kitchen.sh" "$work/build"
[ ! -f "$out3/mixed/no_bc.txt" ] || fail "a fine-tuning run started before its BC policy existed"
[ -f "$out3/partial/bc/done_at" ] || fail "Partial's BC did not run"
awk -v s="$(head -1 "$out3/mixed/dppo_s42/started_at")" -v e="$(cat "$out3/partial/bc/done_at")" 'BEGIN { exit !(s < e) }' ||
  fail "Mixed's fine-tuning waited for Partial's BC"
grep -q "complete: no BC policy" "$out3/study.log" || fail "a run without a BC policy was not refused"
[ ! -d "$out3/complete/dppo_s42" ] || fail "a run without a BC policy was started"

sleep 0.5
if pgrep -f "$work/build/bin/dia" > /dev/null; then fail "a stand-in dia is still running"; fi
echo "run_kitchen.sh milestones, archive and restore: ok"
