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
# Bad input is refused with exit status 2 (arguments) or 1 (file) and a message naming it.
refused() {
  want=$1; pattern=$2; shift 2
  err=$("$controller" "$@" 2>&1 >/dev/null)
  rc=$?
  [ "$rc" -eq "$want" ] || { echo "FAIL: '$*' exited $rc, expected $want"; exit 1; }
  echo "$err" | grep -q -e "$pattern" || { echo "FAIL: '$*' said '$err'"; exit 1; }
}
refused 2 '--hz must be' "$ckpt" --hz 0
refused 2 '--rt-priority must be' "$ckpt" --rt-priority 0
refused 2 '--steps-per-tick must be' "$ckpt" --steps-per-tick x
refused 1 'nonexistent.dia' /nonexistent.dia
echo "PASS"
