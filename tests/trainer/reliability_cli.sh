#!/usr/bin/env bash
# issue 12's CLI failures outside fine-tuning, reproduced through the `dia` binary:
#  - `dia demos` on a full disk: a clear error, exit 1, no crash at exit (it segfaulted in
#    H5F__close_cb), no partial file. The disk is full twice: RLIMIT_FSIZE with SIGXFSZ
#    ignored (writes fail with EFBIG; works unprivileged), and a 64 KiB tmpfs when this
#    process may mount one (root; skipped otherwise, the first case still runs).
#  - `dia demos --episodes 0` is an error (it wrote 100 episodes).
#  - `dia demo --runtime-only --keep <unwritable>` leaves no temporary directory.
#  - `dia plot-paths --out <missing dir>/x.png` creates the directory, as every output path
#    does (docs/RELIABILITY.md, "Output paths"); one that cannot be written is named, not
#    blamed on gnuplot.
#  - a FIFO as --checkpoint does not hang.
# Usage: reliability_cli.sh DIA_BINARY
set -euo pipefail
# shellcheck source=../common/cli_checks.sh
source "$(dirname "${BASH_SOURCE[0]}")/../common/cli_checks.sh"  # fail, expect_error
dia=$1
work=$(mktemp -d)
mnt=""
cleanup() {
  [ -n "$mnt" ] && umount "$mnt" 2> /dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
cd "$work"

# ---- dia demos on a full disk ----------------------------------------------------------
full_disk_case() {  # $1 = output path on a "full" filesystem, rest = wrapper
  local out=$1; shift
  local rc=0
  # 100 demonstrations (~300 KB): more than the 64 KB either "disk" holds (the default set of 8 fits).
  "$@" "$dia" demos --task avoid --variant m1 --episodes 100 --out "$out" > out.txt 2> err.txt || rc=$?
  [ "$rc" -eq 1 ] || { cat err.txt; fail "demos on a full disk: rc $rc (139 = the old segfault)"; }
  grep -q "writing demonstrations failed" err.txt || { cat err.txt; fail "unclear full-disk error"; }
  grep -qE "No space left on device|File too large" err.txt || { cat err.txt; fail "error lacks the cause"; }
  [ -e "$out" ] && fail "a partial $out exists"
  ls "$(dirname "$out")" | grep -q "\.tmp\." && fail "a temporary file was left behind"
  return 0
}
fsize() { (trap '' XFSZ; ulimit -f 64; exec "$@"); }
full_disk_case "$work/fsize.hdf5" fsize
mkdir -p tiny
if mount -t tmpfs -o size=64k tmpfs tiny 2> /dev/null; then
  mnt=$work/tiny
  full_disk_case "$work/tiny/demos.hdf5"
  echo "tmpfs case ran"
else
  echo "tmpfs case skipped (cannot mount; the RLIMIT_FSIZE case ran)"
fi
# The same command with room succeeds (the fix did not break writing).
"$dia" demos --task avoid --variant m1 --episodes 5 --out ok.hdf5 > /dev/null
[ -s ok.hdf5 ] || fail "demos with room wrote nothing"

# ---- --episodes 0 ------------------------------------------------------------------------
expect_error "--episodes" "$dia" demos --task avoid --variant m1 --episodes 0 --out zero.hdf5
[ -e zero.hdf5 ] && fail "--episodes 0 wrote a file"

# ---- demo --runtime-only --keep <unwritable>: no temp dir leak ---------------------------
export TMPDIR=$work/tmp
mkdir -p "$TMPDIR"
# A missing directory would now be created, so the path runs through a regular file.
: > "$work/not_a_dir"
for i in 1 2 3; do
  expect_error "not_a_dir/k.dia" "$dia" demo --runtime-only --calls 1 --keep "$work/not_a_dir/k.dia"
done
[ -z "$(ls -A "$TMPDIR")" ] || { ls -la "$TMPDIR"; fail "demo leaked temporary directories"; }
"$dia" demo --runtime-only --calls 2 --keep "$work/kept.dia" > /dev/null
[ -s kept.dia ] || fail "--keep did not write"
[ -z "$(ls -A "$TMPDIR")" ] || fail "a successful demo left its temporary directory"
unset TMPDIR

# ---- plot-paths into a missing directory, and into one that cannot be made ---------------
"$dia" plot-paths --dataset ok.hdf5 --out "$work/missing/p.png" > out.txt 2> err.txt ||
  { cat err.txt; fail "plot-paths into a missing directory failed"; }
[ -s "$work/missing/p.png" ] || fail "plot-paths did not write into the directory it created"
expect_error "not_a_dir/p.png" "$dia" plot-paths --dataset ok.hdf5 --out "$work/not_a_dir/p.png"
grep -q gnuplot err.txt && { cat err.txt; fail "the error blames gnuplot"; }

# ---- a FIFO as a checkpoint ---------------------------------------------------------------
mkfifo pipe.dia
rc=0
timeout 20 "$dia" eval --checkpoint pipe.dia --task avoid > out.txt 2> err.txt || rc=$?
[ "$rc" -eq 124 ] && fail "dia eval hung on a FIFO"
[ "$rc" -ne 0 ] || fail "a FIFO was accepted as a checkpoint"
grep -q "not a regular file" err.txt || { cat err.txt; fail "unclear FIFO error"; }
echo "CLI reliability checks passed"
