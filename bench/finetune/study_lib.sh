# Shared by the study runners (run_results.sh, run_kitchen.sh): `. bench/finetune/study_lib.sh
# BUILD_DIR` from the repository's root, after setting OUT (the study's run directory) and
# STAGES (the runner's stages, the first its default).
#   STAGE        the stage to run (default the first of STAGES); any other exits 2. The stage
#                `commands` (a runner that has it prints its step commands) needs no build and
#                writes nothing: the rest of this file is skipped for it.
#   DIA          BUILD_DIR/bin/dia, with the build's own libdia on LD_LIBRARY_PATH (also when
#                the binary was copied out of its tree: a frozen study build)
#   JOBS         runs side by side (default 2)
#   one_thread   the overrides for one trainer and one env thread: results do not depend on
#                the thread counts (FinetuneLoop.ThreadCountDoesNotChangeResults), and two
#                single-threaded runs keep 2 cores busier than one two-threaded run
#   rev          the code that makes the runs: a frozen study build names its commit in
#                BUILD/PROVENANCE ("built from <sha> ..."); otherwise the checkout's, flagged
#                "+uncommitted" when its sources differ.
#   require_code COMMIT PATHSPEC...
#                exits 2 unless the runs' code is COMMIT's: a frozen build must name it, a
#                checkout build must match it in PATHSPEC (committed or not); then rev=COMMIT.
#                For a study that spans sessions and machines, so that its runs do not mix code.
#   log MSG      appends MSG, the time and the load average to OUT/study.log.
#   provenance D appends run directory D, rev and the time to OUT/provenance.txt.
STAGE=${STAGE:-${STAGES%% *}}
if [[ " $STAGES " != *" $STAGE "* ]]; then
  echo "${0##*/}: STAGE must be one of: $STAGES (got '$STAGE')" >&2
  exit 2
fi
one_thread="train.n_threads=1 env.n_threads=1"
[ "$STAGE" = commands ] && { DIA=dia; return 0; }
DIA="$(cd "$1" && pwd)/bin/dia"
export LD_LIBRARY_PATH="$(dirname "$(dirname "$DIA")")/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
JOBS=${JOBS:-2}
mkdir -p "$OUT"
study_build_dir=$(dirname "$(dirname "$DIA")")
if [ -f "$study_build_dir/PROVENANCE" ]; then
  rev=$(awk '{print substr($3, 1, 7); exit}' "$study_build_dir/PROVENANCE")
else
  rev=$(git rev-parse --short HEAD)
  git diff --quiet HEAD -- trainer runtime models configs || rev="$rev+uncommitted"
fi
require_code() {  # commit pathspec...
  local commit=${1:0:7}; shift
  if [ -f "$study_build_dir/PROVENANCE" ]; then
    [ "$rev" = "$commit" ] || { echo "${0##*/}: the build is of $rev, the study's runs are of $commit" >&2; exit 2; }
  elif ! git diff --quiet "$commit" -- "$@"; then
    echo "${0##*/}: $* differ from the study's $commit (git diff $commit --stat -- $*)" >&2
    exit 2
  fi
  rev=$commit  # the runs' code is that commit's, whatever the checkout's HEAD
}
log() { echo "$* $(date -u +%FT%TZ) load $(cut -d' ' -f1-3 /proc/loadavg)" >> "$OUT/study.log"; }
provenance() { echo "$1 $rev $(date -u +%FT%TZ)" >> "$OUT/provenance.txt"; }
