# Shared by the study runners (run_results.sh, run_kitchen.sh); source it after setting DIA
# (the dia binary) and OUT (the study's run directory).
#   rev          the code that makes the runs: a frozen study build names its commit in
#                BUILD/PROVENANCE ("built from <sha> ..."); otherwise the checkout's, flagged
#                "+uncommitted" when its sources differ.
#   log MSG      appends MSG, the time and the load average to OUT/study.log.
#   provenance D appends run directory D, rev and the time to OUT/provenance.txt.
study_build_dir=$(dirname "$(dirname "$DIA")")
if [ -f "$study_build_dir/PROVENANCE" ]; then
  rev=$(awk '{print substr($3, 1, 7); exit}' "$study_build_dir/PROVENANCE")
else
  rev=$(git rev-parse --short HEAD)
  git diff --quiet HEAD -- trainer runtime models configs || rev="$rev+uncommitted"
fi
log() { echo "$* $(date -u +%FT%TZ) load $(cut -d' ' -f1-3 /proc/loadavg)" >> "$OUT/study.log"; }
provenance() { echo "$1 $rev $(date -u +%FT%TZ)" >> "$OUT/provenance.txt"; }
