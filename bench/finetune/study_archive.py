#!/usr/bin/env python3
"""Keeps a study's results across machines: the small files of a run directory in git.

A session's machine does not outlive it, and a study's run directory (runs/..., untracked: its
checkpoints are hundreds of MB) goes with it. This copies what the reports read, and what an
unfinished BC needs to continue, into a tracked directory, and copies it back on a new machine.

  study_archive.py archive OUT ARCHIVE --milestone K [--finetune-states]
  study_archive.py restore ARCHIVE OUT

archive keeps:
- the study's logs and text files (study.log, provenance.txt, demos.txt, flow_demos.*, *.log);
- each BC run (a directory named bc): config, metrics, evaluations and flow plots, and its
  checkpoint/final.dia (the fine-tuning's base policy, ~1.2 MB) or, while it trains, the latest
  resume pair (state_N.dia and bc_state_N.bin, ~3.6 MB) and checkpoint/latest;
- each fine-tuning run (a directory with metrics.jsonl) that has finished or reached the
  milestone K: config, metrics, evaluations, flow plots and checkpoint/latest, and its log.
  Not its checkpoints (~29 MB per DIA save): continuing past the milestone on another machine
  needs them, and a run below the milestone is left out entirely, so that it starts afresh
  there (every run is deterministic for its seed, so a restart repeats the same numbers).
  With --finetune-states, every unfinished run keeps its latest resume pair (policy_N.dia and
  state_N.bin), and a run below the milestone is kept too, so that each continues there: a
  run below the milestone from where it was, a run at the milestone on to the final
  iteration. For when a session ends with hours of runs done, at ~29 MB per DIA run in git
  (~4.4 MB per DPPO run); a pair at the milestone does not change until its run goes on.
Demonstration datasets are left out too: `dia demos --seed 0` writes the same data again.

The archive is replaced atomically (written beside it, then renamed). restore copies into OUT
only the files OUT does not have, so it never overwrites a newer local result.
"""
import argparse
import os
import shutil
import sys

SMALL = (".json", ".jsonl", ".csv", ".txt", ".log", ".png", ".yaml")


def latest(run):
    try:
        with open(os.path.join(run, "checkpoint", "latest")) as f:
            return f.read().strip()
    except OSError:
        return None


def resume_pair(out, ck, names):
    """The paths ck/name of a checkpoint's files if all are in out, else None."""
    pair = [os.path.join(ck, n) for n in names]
    return pair if all(os.path.isfile(os.path.join(out, p)) for p in pair) else None


def small_files(d):
    """The small files directly in d (not in its subdirectories)."""
    return [n for n in sorted(os.listdir(d))
            if os.path.isfile(os.path.join(d, n)) and (n.endswith(SMALL) or n == ".dia_run")]


def select(out, milestone, finetune_states=False):
    """Paths (relative to out) to archive, and the fine-tuning runs left out."""
    keep, skipped_runs = [], []
    for root, dirs, _ in os.walk(out):
        dirs.sort()
        rel = os.path.relpath(root, out)
        if rel != "." and os.path.basename(rel) == "checkpoint":
            continue  # handled with its run
        is_bc = os.path.basename(root) == "bc" and os.path.isfile(os.path.join(root, "config.yaml"))
        is_ft = os.path.isfile(os.path.join(root, "metrics.jsonl"))
        files = [os.path.normpath(os.path.join(rel, n)) for n in small_files(root)]
        if is_ft:
            tag = latest(root)
            done = os.path.isfile(os.path.join(root, "final_eval.json"))
            at_milestone = bool(tag and tag.isdigit() and int(tag) >= milestone)
            pair = []
            if finetune_states and not done and tag:
                pair = resume_pair(out, os.path.join(rel, "checkpoint"),
                                   [f"policy_{tag}.dia", f"state_{tag}.bin"]) or []
            if not done and not at_milestone and not pair:
                skipped_runs.append(rel)
                dirs[:] = []
                continue
            files += pair
            keep += files + ([os.path.join(rel, "checkpoint", "latest")] if tag else [])
            dirs[:] = []
        elif is_bc:
            keep += files
            ck = os.path.join(rel, "checkpoint")
            if os.path.isfile(os.path.join(out, ck, "final.dia")):
                keep.append(os.path.join(ck, "final.dia"))
            elif (tag := latest(root)) and (pair := resume_pair(out, ck, [f"state_{tag}.dia", f"bc_state_{tag}.bin"])):
                keep += pair + [os.path.join(ck, "latest")]
            dirs[:] = []
        else:
            keep += files
    # A run's log sits beside its directory (OUT/V/dia_s42.log): drop those of left-out runs.
    left_out_logs = {r + ".log" for r in skipped_runs}
    keep = [k for k in keep if k not in left_out_logs]
    return keep, skipped_runs


def archive(out, dest, milestone, finetune_states):
    keep, skipped = select(out, milestone, finetune_states)
    tmp = dest.rstrip("/") + ".tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    for rel in keep:
        os.makedirs(os.path.dirname(os.path.join(tmp, rel)), exist_ok=True)
        shutil.copy2(os.path.join(out, rel), os.path.join(tmp, rel))
    os.makedirs(tmp, exist_ok=True)
    old = dest.rstrip("/") + ".old"
    shutil.rmtree(old, ignore_errors=True)
    if os.path.exists(dest):
        os.rename(dest, old)
    os.rename(tmp, dest)
    shutil.rmtree(old, ignore_errors=True)
    size = sum(os.path.getsize(os.path.join(dest, k)) for k in keep)
    print(f"archived {len(keep)} files ({size / 1e6:.1f} MB) of {out} in {dest}")
    for r in skipped:
        print(f"  left out {r}: below the milestone {milestone}, starts afresh after a restore")


def restore(src, out):
    n = 0
    for root, _, files in os.walk(src):
        for name in files:
            rel = os.path.relpath(os.path.join(root, name), src)
            dst = os.path.join(out, rel)
            if os.path.exists(dst):
                continue
            os.makedirs(os.path.dirname(dst), exist_ok=True)
            shutil.copy2(os.path.join(src, rel), dst + ".tmp")
            os.replace(dst + ".tmp", dst)
            n += 1
    print(f"restored {n} files from {src} into {out}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("archive")
    a.add_argument("out")
    a.add_argument("dest")
    a.add_argument("--milestone", type=int, required=True)
    a.add_argument("--finetune-states", action="store_true",
                   help="also keep the runs below the milestone, with their latest resume pair")
    r = sub.add_parser("restore")
    r.add_argument("src")
    r.add_argument("out")
    args = ap.parse_args()
    if args.cmd == "archive":
        if not os.path.isdir(args.out):
            sys.exit(f"study_archive.py: {args.out}: no such run directory")
        if args.milestone < 1:
            sys.exit("study_archive.py: --milestone must be positive")
        archive(args.out, args.dest, args.milestone, args.finetune_states)
    else:
        if not os.path.isdir(args.src):
            sys.exit(f"study_archive.py: {args.src}: no such archive")
        restore(args.src, args.out)


if __name__ == "__main__":
    main()
