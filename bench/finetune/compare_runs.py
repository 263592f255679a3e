#!/usr/bin/env python3
"""Compares two fine-tuning run directories for a behaviour-preserving change (issue 15).

Every non-time column of metrics.csv must be identical (as text: the CSV holds round-trip
precision) and every .dia file under checkpoint/ byte-identical. With --checkpoint-diff
BIN (bench/finetune's dia_checkpoint_diff), checkpoints whose bytes differ are compared
again with their config text and creator ignored: `dia demo` records its configs'
temporary directory in the config text, and the creator names the dia version, so two demo
runs differ in those bytes (and the CRC) and, if the change preserved behaviour, nowhere
else. Prints what differs and exits 1 if anything does.

Usage: compare_runs.py RUN_A RUN_B [--checkpoint-diff BIN]
"""
import argparse
import csv
import filecmp
import pathlib
import subprocess
import sys

TIME_COLUMNS = {"t_rollout", "t_advantages", "t_update", "t_critics", "t_eval", "t_total", "t_wall"}


def rows(run):
    with open(run / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


def main():
    ap = argparse.ArgumentParser(description="compare two fine-tuning run directories")
    ap.add_argument("a", type=pathlib.Path)
    ap.add_argument("b", type=pathlib.Path)
    ap.add_argument("--checkpoint-diff", help="dia_checkpoint_diff binary")
    args = ap.parse_args()
    a, b = args.a, args.b
    bad = 0
    ra, rb = rows(a), rows(b)
    if len(ra) != len(rb):
        print(f"metrics.csv: {len(ra)} rows vs {len(rb)}")
        bad += 1
    if ra and rb and list(ra[0]) != list(rb[0]):
        print(f"metrics.csv header differs:\n  {list(ra[0])}\n  {list(rb[0])}")
        bad += 1
    compared = 0
    for i, (x, y) in enumerate(zip(ra, rb)):
        for col in x:
            if col in TIME_COLUMNS or col.startswith("t_"):
                continue
            compared += 1
            if x[col] != y.get(col):
                print(f"metrics.csv row {i} column {col}: {x[col]} vs {y.get(col)}")
                bad += 1
    ca = sorted(p.relative_to(a) for p in (a / "checkpoint").rglob("*.dia"))
    cb = sorted(p.relative_to(b) for p in (b / "checkpoint").rglob("*.dia"))
    if ca != cb:
        print(f"checkpoint files differ: {ca} vs {cb}")
        bad += 1
    same_model = 0
    for p in ca:
        if p not in cb or filecmp.cmp(a / p, b / p, shallow=False):
            continue
        if args.checkpoint_diff:
            r = subprocess.run([args.checkpoint_diff, str(a / p), str(b / p), "--ignore-config"],
                               capture_output=True, text=True)
            if r.returncode == 0:
                same_model += 1
                continue
            print(r.stdout.strip() or r.stderr.strip())
        print(f"{p}: bytes differ")
        bad += 1
    extra = f" ({same_model} differ only in their config text / creator)" if same_model else ""
    print(f"{compared} metric cells and {len(ca)} checkpoints compared{extra}: "
          f"{'identical' if not bad else f'{bad} differences'}")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
