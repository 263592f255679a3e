#!/usr/bin/env bash
# bench/finetune/run_kitchen.sh's milestones (STOP_AT) with a stand-in for dia: a script
# whose `finetune` saves checkpoint/latest every 5 one-second "iterations" (atomically, as
# dia does) and records how it was started. Asserts that every run pauses at the milestone
# and no later, that a rerun at the same milestone starts nothing, that a higher milestone
# resumes each run (--resume) from where it paused, that a bad STOP_AT is refused, and that
# no stand-in process is left running.
# Usage: kitchen_runner_cli.sh SOURCE_DIR
set -euo pipefail
src=$1
work=$(mktemp -d)
trap 'pkill -f "$work/build/bin/dia" 2>/dev/null || true; rm -rf "$work"' EXIT
mkdir -p "$work/build/bin" "$work/build/lib"
cat > "$work/build/bin/dia" <<'EOF'
#!/usr/bin/env bash
cmd=$1; shift
case $cmd in
  finetune)
    if [ "$1" = --resume ]; then run=$2; else
      for a in "$@"; do case $a in logdir=*) run=${a#logdir=};; esac; done
      mkdir -p "$run/checkpoint"; echo 0 > "$run/checkpoint/latest"
    fi
    echo "$cmd $*" >> "$run/starts.txt"
    i=$(cat "$run/checkpoint/latest")
    while [ "$i" -lt 600 ]; do
      sleep 1; i=$((i + 1))
      if [ $((i % 5)) = 0 ]; then
        touch "$run/checkpoint/policy_$i.dia"
        echo $i > "$run/checkpoint/latest.tmp" && mv "$run/checkpoint/latest.tmp" "$run/checkpoint/latest"
      fi
    done
    echo '{}' > "$run/final_eval.json";;
  *) echo "stand-in dia: $cmd is not part of this test" >&2; exit 1;;
esac
EOF
chmod +x "$work/build/bin/dia"
echo "built from 0000000 (the test's stand-in)" > "$work/build/PROVENANCE"  # the runner's rev, without git
out=$work/out
mkdir -p "$out/complete/bc/checkpoint"
touch "$out/complete/demos.hdf5" "$out/complete/flow_demos.png" "$out/complete/bc/checkpoint/final.dia"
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
  [ ! -f "$out/complete/${m}_s42/final_eval.json" ] || fail "$m ran to the end"
done

start=$(date +%s)
runner 5
[ $(($(date +%s) - start)) -le 2 ] || fail "a rerun at the same milestone took $(($(date +%s) - start)) s"
for m in dppo dia; do
  [ "$(wc -l < "$out/complete/${m}_s42/starts.txt")" = 1 ] || fail "a rerun at the same milestone started $m again"
done

runner 10
for m in dppo dia; do
  [ "$(latest $m)" = 10 ] || fail "$m paused at $(latest $m), not at the milestone 10"
  tail -1 "$out/complete/${m}_s42/starts.txt" | grep -q -- "--resume" || fail "$m was not resumed"
done

if runner 7 2> "$work/bad.err"; then fail "STOP_AT=7 was accepted"; fi
grep -q "STOP_AT must be a multiple of 5" "$work/bad.err" || fail "no clear message for STOP_AT=7: $(cat "$work/bad.err")"

sleep 0.5
if pgrep -f "$work/build/bin/dia" > /dev/null; then fail "a stand-in dia is still running"; fi
echo "run_kitchen.sh milestones: ok"
