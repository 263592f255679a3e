#!/usr/bin/env python3
"""The Q-default sweep's table (bench/finetune/q_sweep.sh), from its run directories.

Per arm, over the seeds: the final deterministic evaluation (50 episodes, final_eval.json),
the train-mode (exploring) return of the last 5 iterations, the median over iterations of
q_return_corr and q_sd_ratio (SPEC 6.1 health), and the mean iteration time.
Usage: q_sweep_table.py OUT "name|overrides;..." SEED...
"""
import csv
import json
import statistics
import sys


def nums(rows, key):
    out = []
    for r in rows:
        v = r.get(key, "NaN")
        if v not in ("NaN", "", None):
            out.append(float(v))
    return out


def ms(xs):
    if not xs:
        return "n/a"
    sd = statistics.stdev(xs) if len(xs) > 1 else 0.0
    return f"{statistics.mean(xs):.1f} ± {sd:.1f}"


def main():
    out, arms, seeds = sys.argv[1], sys.argv[2], sys.argv[3:]
    print(f"| arm | overrides | final eval return (mean ± sd, {len(seeds)} seeds) | success | per seed | "
          "train return, last 5 itr | median q_return_corr | median q_sd_ratio | s/itr |")
    print("|---|---|---|---|---|---|---|---|---|")
    for arm in arms.split(";"):
        name, ov = arm.split("|", 1)
        ev, tr, corr, sdr, tit, missing = [], [], [], [], [], []
        for s in seeds:
            run = f"{out}/{name}_s{s}"
            try:
                e = json.load(open(f"{run}/final_eval.json"))
                rows = list(csv.DictReader(open(f"{run}/metrics.csv")))
            except OSError:
                missing.append(s)
                continue
            ev.append((e["mean_return"], e["success_rate"]))
            tr.append(statistics.mean(nums(rows[-5:], "train_return")))
            c, d = nums(rows, "q_return_corr"), nums(rows, "q_sd_ratio")
            if c:
                corr.append(statistics.median(c))
                sdr.append(statistics.median(d))
            tit.append(statistics.mean(nums(rows, "t_total")))
        ret = [r for r, _ in ev]
        succ = f"{statistics.mean(s for _, s in ev):.2f}" if ev else "n/a"
        per = ", ".join(f"{r:.1f}" for r in ret) + (f" (missing {' '.join(missing)})" if missing else "")
        c = f"{statistics.mean(corr):.2f}" if corr else "n/a"
        d = f"{statistics.mean(sdr):.2f}" if sdr else "n/a"
        t = f"{statistics.mean(tit):.1f}" if tit else "n/a"
        print(f"| {name} | `{ov}` | {ms(ret)} | {succ} | {per} | {ms(tr)} | {c} | {d} | {t} |")


if __name__ == "__main__":
    main()
