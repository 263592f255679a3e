#!/usr/bin/env bash
# Runs each libFuzzer harness for a given number of executions (or seconds), from the seed
# corpora in bench/fuzz/corpus/, and prints one summary line per harness: executions,
# crashes, and the command. Usage:
#   bench/fuzz/run.sh [-n RUNS | -t SECONDS] [-b BUILD_DIR] [HARNESS...]
# HARNESS is checkpoint, hdf5, config or state (default: all four). Builds the harnesses
# first (bench/fuzz/build.sh). A harness stops at its first crash (the reproducer is
# written to BUILD_DIR/fuzz-out/HARNESS/crash-*); exit status 1 if any harness crashed.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
runs=100000; secs=""; build="$root/build-fuzz"
while getopts "n:t:b:" o; do
  case $o in
    n) runs=$OPTARG ;;
    t) secs=$OPTARG ;;
    b) build=$OPTARG ;;
    *) echo "usage: $0 [-n RUNS | -t SECONDS] [-b BUILD_DIR] [HARNESS...]"; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
harnesses=("$@")
[ ${#harnesses[@]} -gt 0 ] || harnesses=(checkpoint hdf5 config state)
bash "$root/bench/fuzz/build.sh" "$build" > /dev/null
status=0
for h in "${harnesses[@]}"; do
  bin="$build/fuzz_$h"
  [ -x "$bin" ] || { echo "fuzz: no harness '$h'"; exit 2; }
  work="$build/fuzz-out/$h"
  rm -rf "$work"
  mkdir -p "$work/corpus"
  # The seeds are copied: libFuzzer adds what it finds to the first corpus directory, and
  # the repository's seeds stay small and fixed.
  cp "$root/bench/fuzz/corpus/$h/"* "$work/corpus/"
  limit=(-runs="$runs")
  [ -n "$secs" ] && limit=(-max_total_time="$secs")
  # -rss_limit_mb: a hostile length field must not make the reader allocate gigabytes.
  cmd=("$bin" "${limit[@]}" -rss_limit_mb=2048 -max_len=65536 -timeout=10
       -artifact_prefix="$work/" -print_final_stats=1 "$work/corpus")
  rc=0
  # Leaks are detected per input; lsan.supp names the one inside libhdf5 we cannot fix.
  LSAN_OPTIONS="suppressions=$root/bench/fuzz/lsan.supp:print_suppressions=0" \
    ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=1 "${cmd[@]}" > "$work/log.txt" 2>&1 || rc=$?
  execs=$(grep -Eo 'stat::number_of_executed_units: *[0-9]+' "$work/log.txt" | grep -Eo '[0-9]+$' || true)
  [ -n "$execs" ] || execs=$(grep -Eo '^#[0-9]+' "$work/log.txt" | tail -1 | tr -d '#' || true)
  crashes=$(ls "$work" | grep -cE '^(crash|leak|timeout|oom)-' || true)
  echo "fuzz $h: executions ${execs:-?}, crashes $crashes, rc $rc, corpus $(ls "$work/corpus" | wc -l) files," \
       "command: ${cmd[*]}"
  if [ "$rc" -ne 0 ] || [ "$crashes" -ne 0 ]; then
    status=1
    grep -E "ERROR|SUMMARY|==[0-9]+==|#[0-9]+ 0x" "$work/log.txt" | head -20
  fi
done
exit $status
