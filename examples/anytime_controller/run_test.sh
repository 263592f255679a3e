#!/bin/sh
# ctest driver for anytime_controller (examples/anytime_controller/CMakeLists.txt):
#   run_test.sh CONTROLLER CHECKPOINT
# 0.5 s at 400 Hz = 200 ticks on the Avoid preset (K 20, act_steps 4: 5 steps per tick, a
# chunk every 4 ticks -> the first chunk + 50 computed in the loop = 51). Asserts the exit
# status (non-zero on any API error or a chunk that differs from dia_policy_act), the
# counts and that the statistics were printed. Timing values are printed, never asserted.
controller=$1
ckpt=$2
out=$("$controller" "$ckpt" --hz 400 --seconds 0.5)
rc=$?
echo "$out"
[ "$rc" -eq 0 ] || { echo "FAIL: exit status $rc"; exit 1; }
check() {
  echo "$out" | grep -Eq "$1" || { echo "FAIL: no line matching '$1'"; exit 1; }
}
check '^ticks: 200 actions: 200 chunks: 51$'
check '^tick work us: p50 [0-9.]+ p99 [0-9.]+ max [0-9.]+$'
check '^tick cpu us: p50 [0-9.]+ p99 [0-9.]+ max [0-9.]+$'
check '^wake-up lateness us: p50 [0-9.]+ p99 [0-9.]+ max [0-9.]+$'
check '^deadline misses: [0-9]+ of 200 ticks; chunk underruns: 0$'
check '^verify: 51 chunks bit-identical to dia_policy_act$'
# Bad input is refused with a message, not a crash.
if "$controller" "$ckpt" --hz 0 >/dev/null 2>&1; then echo "FAIL: --hz 0 accepted"; exit 1; fi
if "$controller" /nonexistent.dia >/dev/null 2>&1; then echo "FAIL: missing file accepted"; exit 1; fi
echo "PASS"
