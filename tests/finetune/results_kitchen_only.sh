#!/usr/bin/env bash
# bench/finetune/make_results.py --kitchen-only: rewrites only the Kitchen section of
# docs/RESULTS.md from docs/results/kitchen.md (one heading level down, image paths from docs/),
# keeping the Avoid sections byte for byte, for a machine without the Avoid study's run
# directory. Also: a RESULTS.md without a Kitchen section, and a missing run directory in the
# full mode, get a clear error and rc != 0.
# Usage: results_kitchen_only.sh SOURCE_DIR
. "$(dirname "$0")/report_scratch.sh" "$1"
printf '# Results\n\n## The Avoid table\n\n| a | b |\n\n## Kitchen: old\n\nold text\n' > docs/RESULTS.md
printf '# Kitchen: new\n\nnew text ![f](kitchen_flow_mixed_dia.png) [p](kitchen_protocol1.md)\n\n## Study\n' \
  > docs/results/kitchen.md
python3 "$src/bench/finetune/make_results.py" --kitchen-only < docs/RESULTS.md > out.md
expected='# Results

## The Avoid table

| a | b |

## Kitchen: new

new text ![f](results/kitchen_flow_mixed_dia.png) [p](results/kitchen_protocol1.md)

### Study'
[ "$(cat out.md)" = "$expected" ] || fail "unexpected output:
$(cat out.md)"

printf '# Results\n\n## The Avoid table\n' > no_kitchen.md
if python3 "$src/bench/finetune/make_results.py" --kitchen-only < no_kitchen.md > /dev/null 2> err.txt; then
  fail "a RESULTS.md without a Kitchen section was accepted"
fi
grep -q "no '## Kitchen:' section" err.txt || fail "unclear message: $(cat err.txt)"

if python3 "$src/bench/finetune/make_results.py" "$work/missing" m1 42 > /dev/null 2> err.txt; then
  fail "a missing run directory was accepted"
fi
grep -q "no such run directory" err.txt || fail "unclear message: $(cat err.txt)"
echo "make_results.py --kitchen-only: ok"
