# Sourced by the tests of the study-report scripts (bench/finetune/make_*results.py), which
# write into ./docs: src=SOURCE_DIR ($1), fail(), and a scratch working directory with an
# empty docs/results, removed on exit.
set -euo pipefail
src=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
cd "$work"
mkdir -p docs/results
