# Sourced by the CLI test scripts (tests/*/..._cli.sh): a failure message, and a check that
# a command fails as an error (an exit status, not a signal) with a given message on stderr.
fail() { echo "FAIL: $*"; exit 1; }
# expect_status LO HI NEEDLE CMD...: CMD exits with LO..HI and prints NEEDLE on stderr.
expect_status() {
  local lo=$1 hi=$2 needle=$3; shift 3
  local rc=0
  "$@" > out.txt 2> err.txt || rc=$?
  { [ "$rc" -ge "$lo" ] && [ "$rc" -le "$hi" ]; } || { cat out.txt err.txt; fail "rc $rc (want $lo..$hi) for: $*"; }
  grep -qF -- "$needle" err.txt || { cat out.txt err.txt; fail "no '$needle' in the error of: $*"; }
}
expect_fail() { expect_status 1 1 "$@"; }     # exactly 1: the CLI's error status
expect_error() { expect_status 1 125 "$@"; }  # any error status, no crash
