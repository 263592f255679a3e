#!/usr/bin/env bash
# bench/finetune/make_kitchen_results.py on a made-up study directory: the train figures pool
# the episodes of the last 10 iterations weighted by train_episodes (with
# env.reset_at_iteration false the count falls towards 0, and a plain mean over iterations would
# give a 2-episode iteration the weight of a 40-episode one), iterations without episodes are
# skipped, the count is printed, the last periodic evaluation is reported, seeds compared at the
# same iteration get a mean row with their spread, the first evaluation to reach 50% and 75%
# success is found on the horizon both methods share (with a mean row over seeds sharing one
# horizon), the s/iteration is a median (robust to a pause between sessions), and the
# learning-curve figure is written with a column per variant and three rows, and the report gives
# the commands that make the study and itself, its step commands the runner's own (STAGE=commands).
# Usage: kitchen_results.sh SOURCE_DIR
. "$(dirname "$0")/report_scratch.sh" "$1"
for m in dppo dia; do
  d=study/mixed/${m}_s42
  mkdir -p "$d"
  {
    echo "itr,train_return,train_success,train_episodes,eval_return,eval_success,t_total,t_eval,t_critics"
    # Iteration 0 falls outside the window of iteration 10; 9 has no episode (NaN, as the
    # trainer writes it); 10 has 2 full-task successes. Pooled over 1..10: (8*40*1 + 2*4) / 322.
    echo "0,3.0,0,40,2.05,0.025,30,5,10"
    for i in 1 2 3 4 5 6 7 8; do echo "$i,1.0,0,40,NaN,NaN,30,0,10"; done
    echo "9,NaN,NaN,0,NaN,NaN,30,0,10"
    echo "10,4.0,1,2,3.4,0.4,30,5,10"
  } > "$d/metrics.csv"
  echo '{"episodes": 100, "mean_return": 3.1, "success_rate": 0.3}' > "$d/eval_itr10.json"
done
# DIA's evaluation at 10 reaches 80% full-task success, DPPO's 40%.
sed -i 's/^10,4.0,1,2,3.4,0.4,/10,4.0,1,2,3.4,0.8,/' study/mixed/dia_s42/metrics.csv
# DPPO's iteration 5 was paused between sessions (2000 s of wall time): the runs table's
# s/iteration is the median, 30.0 (10.0), where the mean would be 208.2.
sed -i 's/^5,1.0,0,40,NaN,NaN,30,0,10$/5,1.0,0,40,NaN,NaN,2000,0,10/' study/mixed/dppo_s42/metrics.csv
# Seed 43 is compared at the same k: a row gives the two seeds' mean and their spread.
# Seed 44 has no snapshot and is left out of it.
for m in dppo dia; do mkdir -p study/mixed/${m}_s43 study/mixed/${m}_s44; done
echo '{"episodes": 100, "mean_return": 3.3, "success_rate": 0.5}' > study/mixed/dppo_s43/eval_itr10.json
echo '{"episodes": 100, "mean_return": 3.5, "success_rate": 0.7}' > study/mixed/dia_s43/eval_itr10.json
echo '{"episodes": 100, "mean_return": 1.0, "success_rate": 0.0}' > study/mixed/dia_s44/eval_itr10.json
# Seed 44 has curves that share seed 42's horizon (10): the how-fast table gets a row for it and a
# mean row. DPPO reaches 50% at 10 and never 75%; DIA reaches 50% at 0 and 75% at 10.
for m in dppo dia; do
  echo "itr,train_return,train_success,train_episodes,eval_return,eval_success,t_total,t_eval,t_critics" > study/mixed/${m}_s44/metrics.csv
done
printf '0,1.0,0,40,2.0,0.1,30,5,10\n10,1.0,0,40,3.0,0.6,30,5,10\n' >> study/mixed/dppo_s44/metrics.csv
printf '0,1.0,0,40,3.0,0.6,30,5,10\n10,1.0,0,40,3.5,0.8,30,5,10\n' >> study/mixed/dia_s44/metrics.csv
# A Partial pair: the learning curves get a column per variant, and the how-fast table a Partial
# row after Mixed's mean row.
for m in dppo dia; do mkdir -p study/partial/${m}_s42 && cp study/mixed/${m}_s42/metrics.csv study/partial/${m}_s42/; done
python3 "$src/bench/finetune/make_kitchen_results.py" study "42 43 44" > kitchen.md
row=$(grep '^| Mixed | DPPO seed 42 |' kitchen.md) || fail "no runs-table row for Mixed DPPO seed 42"
case "$row" in
  *"| 1.02 / 1% (322 ep.) |"*) ;;
  *) fail "train figures not pooled by episodes (want 1.02 / 1% (322 ep.)): $row" ;;
esac
case "$row" in
  *"| 3.40 / 40% at 10 |"*) ;;
  *) fail "last periodic evaluation not reported (want 3.40 / 40% at 10): $row" ;;
esac
case "$row" in
  *"| 30.0 (10.0) |") ;;
  *) fail "s/iteration not the median over iterations (want 30.0 (10.0)): $row" ;;
esac
cmp=$(grep '^| Mixed | 42 | 10 |' kitchen.md) || fail "no DPPO-against-DIA row at k = 10"
[ "$(grep -o '1.02 / 1% (322 ep.)' <<< "$cmp" | wc -l)" = 2 ] || fail "comparison row's train figures: $cmp"
mean=$(grep '^| Mixed | \*\*mean of seeds 42, 43\*\* | 10 |' kitchen.md) || fail "no seed-mean row for seeds 42, 43 at k = 10"
case "$mean" in
  *"| 3.20 ± 0.14 (40% ± 14) | 3.30 ± 0.28 (50% ± 28) |"*) ;;
  *) fail "seed means (want DPPO 3.20 ± 0.14 (40% ± 14), DIA 3.30 ± 0.28 (50% ± 28)): $mean" ;;
esac
awk '/: DPPO against DIA$/ {f = 1; next} /^## / {f = 0} f' kitchen.md | grep -q '^| Mixed | 44 |' &&
  fail "seed 44 has no DPPO snapshot but has a comparison row"
fast=$(grep '^| Mixed | 42 | 10 | not' kitchen.md) || fail "no how-fast row for Mixed seed 42 at horizon 10"
[ "$fast" = "| Mixed | 42 | 10 | not by 10 | not by 10 | 10 | 10 |" ] || fail "how fast (want DPPO not by 10, DIA 10 and 10): $fast"
grep -q '^| Mixed | 43 | .* | not by' kitchen.md && fail "seed 43 has no curves but a how-fast row"
fast=$(grep '^| Mixed | 44 | 10 |' kitchen.md) || fail "no how-fast row for Mixed seed 44 at horizon 10"
[ "$fast" = "| Mixed | 44 | 10 | 10 | not by 10 | 0 | 10 |" ] || fail "how fast, seed 44 (want 10, not by 10, 0, 10): $fast"
# The mean row: a mean only where both seeds reached the level, else how many did.
fast=$(grep '^| Mixed | \*\*mean of seeds 42, 44\*\* | 10 |' kitchen.md) || fail "no how-fast mean row for seeds 42, 44"
[ "$fast" = "| Mixed | **mean of seeds 42, 44** | 10 | 1 of 2 by 10 | 0 of 2 by 10 | 5 | 10 |" ] ||
  fail "how-fast mean (want 1 of 2 by 10, 0 of 2 by 10, 5, 10): $fast"
order=$(awk '/: how fast$/ {f = 1; next} /^## / {f = 0} f && /^\| (Mixed|Partial) /' kitchen.md | cut -d'|' -f2,3 | tr -d ' ' | tr '\n' ' ')
[ "$order" = "Mixed|42 Mixed|44 Mixed|**meanofseeds42,44** Partial|42 " ] ||
  fail "how-fast rows out of order (want each variant's seeds, then its mean row): $order"
grep -q 'biased towards success' kitchen.md || fail "the protocol does not say the train figures are biased towards success"
[ -s docs/results/kitchen_learning_curves.png ] || fail "no learning-curve figure"
# A PNG's IHDR chunk holds its width and height as big-endian 32-bit integers at bytes 16-23.
read -r width height < <(python3 -c 'import struct, sys; print(*struct.unpack(">II", open(sys.argv[1], "rb").read()[16:24]))' \
  docs/results/kitchen_learning_curves.png)
[ "$width" = 960 ] || fail "learning curves: want two variant columns, 960 px wide, got $width px"
[ "$height" = 1200 ] || fail "learning curves: want three rows (eval return, eval success, train), 1200 px high, got $height px"
grep -q 'kitchen_learning_curves.png' kitchen.md || fail "learning-curve figure not linked"
# The commands that make the study and the report, with the seeds it was given.
awk '/^## Commands$/ {f = 1; next} /^## / {f = 0} f' kitchen.md > commands.md
grep -q '^OUT=runs/kitchen bash bench/finetune/run_kitchen.sh build-study ' commands.md ||
  fail "no Commands section with the runner's command"
grep -q 'make_kitchen_results.py runs/kitchen "42 43 44"' commands.md || fail "the report's command lacks the seeds"
grep -q '^OUT=runs/kitchen STAGE=restore bash bench/finetune/run_kitchen.sh build-study ' commands.md ||
  fail "the Commands section does not say how a new machine restores the study"
# Every step's command is the runner's own (its STAGE=commands), not a copy.
STAGE=commands bash "$src/bench/finetune/run_kitchen.sh" > runner_commands.txt
[ "$(wc -l < runner_commands.txt)" -ge 6 ] || fail "the runner printed $(wc -l < runner_commands.txt) step commands"
while read -r line; do
  grep -qxF "$line" commands.md || fail "the report lacks the runner's step command: $line"
done < runner_commands.txt
echo "kitchen_results: ok"
