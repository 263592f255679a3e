#!/usr/bin/env python3
"""Writes docs/RESULTS.md (stdout) and docs/results/*.png from the final Avoid study's run
directory (bench/finetune/run_results.sh).

Usage: make_results.py OUT "m1 m2 m3" SEED [SEED ...]
       make_results.py --kitchen-only < docs/RESULTS.md   (stdout: the same, its Kitchen
       section rewritten from docs/results/kitchen.md; for when the Avoid study's run directory
       is not on this machine)
Every figure printed here is read from the run files; nothing is typed in by hand except the
paper's numbers (its Avoid table), which are labelled as the paper's.
"""
import csv
import json
import math
import os
import shutil
import statistics
import subprocess
import sys

DOCS = os.path.join("docs", "results")
KITCHEN_HEADING = "## Kitchen:"


def kitchen_section():
    """docs/results/kitchen.md (bench/finetune/run_kitchen.sh, make_kitchen_results.py), one
    heading level down and with its image paths from docs/, so that RESULTS.md holds every study."""
    kitchen = os.path.join(DOCS, "kitchen.md")
    if not os.path.exists(kitchen):
        return []
    with open(kitchen) as f:
        return [("#" + line if line.startswith("#") else line).replace("](kitchen_", "](results/kitchen_")
                for line in f.read().splitlines()]


if len(sys.argv) == 2 and sys.argv[1] == "--kitchen-only":
    lines = sys.stdin.read().splitlines()
    cut = next((i for i, line in enumerate(lines) if line.startswith(KITCHEN_HEADING)), None)
    if cut is None:
        sys.exit(f"make_results.py --kitchen-only: no '{KITCHEN_HEADING}' section in the input")
    print("\n".join(lines[:cut] + kitchen_section()))
    sys.exit(0)
if len(sys.argv) < 4:
    sys.exit(__doc__)
out, variants, seeds = sys.argv[1], sys.argv[2].split(), sys.argv[3:]
if not os.path.isdir(out):
    sys.exit(f"make_results.py: {out}: no such run directory")
PAPER = {"m1": (94.5, 99.4), "m2": (93.6, 98.9), "m3": (94.6, 96.9)}  # DPPO, DIA (paper's table)
LABEL = {"bc": "BC", "dppo": "DPPO", "dia": "DIA", "gauss": "DIA, Gaussian deltas (control)"}
LAST = 5  # train-mode return: mean over the last LAST iterations of each run
# Student's t quantile (0.975) for n - 1 degrees of freedom, n = 2..10.
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262}
os.makedirs(DOCS, exist_ok=True)


def methods_of(v):
    return ["dppo", "dia"] + (["gauss"] if v == "m1" else [])


def run_dir(v, m, s):
    return os.path.join(out, f"avoid_{v}", f"{m}_s{s}")


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except OSError:
        return None


def metrics(v, m, s):
    try:
        with open(os.path.join(run_dir(v, m, s), "metrics.csv")) as f:
            return list(csv.DictReader(f))
    except OSError:
        return None


def num(r, k):
    x = r.get(k, "NaN")
    return float("nan") if x in ("NaN", "", None) else float(x)


def finite(xs):
    return [x for x in xs if x is not None and not math.isnan(x)]


def stats(xs):
    """mean, sd, half-width of the 95% t interval, n."""
    xs = finite(xs)
    n = len(xs)
    if n == 0:
        return float("nan"), float("nan"), float("nan"), 0
    m = statistics.mean(xs)
    sd = statistics.stdev(xs) if n > 1 else float("nan")
    hw = T975.get(n - 1, 1.96) * sd / math.sqrt(n) if n > 1 else float("nan")
    return m, sd, hw, n


def fmt(st, digits=1):
    m, sd, hw, n = st
    if n == 0:
        return "–"
    if n == 1:
        return f"{m:.{digits}f}"
    return f"{m:.{digits}f} ± {sd:.{digits}f} [{m - hw:.{digits}f}, {m + hw:.{digits}f}]"


def publish(src, name):
    if os.path.exists(src):
        shutil.copyfile(src, os.path.join(DOCS, name))
        return f"results/{name}"
    return None


def gnuplot(script):
    subprocess.run(["gnuplot"], input=script.encode(), check=False)


# ---- collect ---------------------------------------------------------------------------
runs = {}  # (v, m) -> list of dicts per finished seed
missing = []
for v in variants:
    for m in methods_of(v):
        lst = []
        for s in seeds:
            rows, ev = metrics(v, m, s), load_json(os.path.join(run_dir(v, m, s), "eval.json"))
            if not rows or ev is None or len(rows) < 51:
                missing.append(f"{v}/{m}_s{s}")
                continue
            lst.append({"seed": s, "rows": rows, "eval": ev,
                        "train_last": statistics.mean(finite([num(r, "train_return") for r in rows[-LAST:]])),
                        "train_last_success": statistics.mean(finite([num(r, "train_success") for r in rows[-LAST:]]))})
        runs[(v, m)] = lst
bc = {v: load_json(os.path.join(out, f"avoid_{v}", "bc", "eval.json")) for v in variants}
prov = {}
if os.path.exists(os.path.join(out, "provenance.txt")):
    for line in open(os.path.join(out, "provenance.txt")):
        parts = line.split()
        if len(parts) >= 3 and not line.startswith("#"):
            prov[parts[0]] = (parts[1], parts[2])
commits = sorted({c for c, _ in prov.values()})
loads = []
if os.path.exists(os.path.join(out, "study.log")):
    for line in open(os.path.join(out, "study.log")):
        if " load " in line:
            loads.append(float(line.split(" load ")[1].split()[0]))

# ---- header ----------------------------------------------------------------------------
P = print
P("# Results: Avoid M1, M2 and M3 — BC, DPPO and DIA (the paper's Avoid table)\n")
P("Generated by `bench/finetune/run_results.sh` (which calls `bench/finetune/make_results.py`)")
P(f"from the run directory `{out}`; every number except the paper's is read from its files.\n")
P("**Recipe:** these runs are DIA recipe v2 with whole-decision minibatches (`train.batch_size_unit:")
P("samples`), the configs of commit b936444. The shipped configs now run the authors' recipe with")
P("minibatches of pairs (docs/FINETUNE.md, \"DIA: the two recipes\"); the study with it, 10 seeds")
P("per arm as docs/results/avoid_power.md requires, has not been run yet.\n")
if missing:
    P(f"**Incomplete: {len(missing)} run(s) not finished and left out:** {', '.join(missing)}.\n")
P("- **Task:** dia's MuJoCo Avoid (models/avoid, D3IL's tracking plant and timing, docs/TASKS.md).")
P("- **BC:** one policy per variant, DPPO's Avoid recipe (`configs/avoid_m*/pretrain.yaml`: 5000")
P("  epochs, batch 16, lr 1e-4 cosine, EMA 0.995 every 10th step from epoch 20, actor [512]^3, K 20)")
P("  on the default 8 scripted demonstrations per variant (`dia demos --task avoid --variant m*`).")
P("- **Fine-tuning:** `configs/avoid_m*/ft_{dppo,dia}.yaml` as shipped, the paper's protocol: 51")
P("  iterations, 50 envs, 25 decisions per env, K 20, K_ft 10, DIA's Q defaults as frozen by the")
P("  tuning sweep (docs/FINETUNE.md). On M1 also the control `dia.inner_deltas=gaussian`.")
P(f"- **Seeds:** {', '.join(seeds)} (the final seeds; the sweep used 0-2).")
P(f"- **Train return:** the exploring sampler's mean episode return over the last {LAST} iterations,")
P("  the quantity the paper's DPPO Avoid configs report (they never evaluate: `val_freq` 100 > 51).")
P("- **Eval:** the final checkpoint (`policy_51.dia`), deterministic sampling, 50 episodes, seed 0")
P("  for every policy (`dia eval --deterministic --episodes 50 --seed 0`).")
P("- Cells read mean ± sd over seeds [95% t interval].")
if commits:
    P(f"- **Code:** commit(s) {', '.join(commits)} (`{out}/provenance.txt` lists each run's).")
if loads:
    P(f"- **Load average** at the end of each run: {min(loads):.1f}-{max(loads):.1f} (`{out}/study.log`).")
P()

# ---- the table -------------------------------------------------------------------------
P("## The Avoid table\n")
P("| variant | method | train return, last 5 itr | train success | eval return | eval success | per-seed eval returns | paper |")
P("|---|---|---|---|---|---|---|---|")
for v in variants:
    b = bc[v]
    if b:
        P(f"| {v.upper()} | BC | – | – | {b['mean_return']:.1f} (sd {b['sd_return']:.1f} over episodes) | "
          f"{b['success_rate']:.2f} | – | – |")
    for m in methods_of(v):
        lst = runs[(v, m)]
        paper = {"dppo": PAPER[v][0], "dia": PAPER[v][1]}.get(m)
        P(f"| {v.upper()} | {LABEL[m]} | {fmt(stats([r['train_last'] for r in lst]))} | "
          f"{fmt(stats([r['train_last_success'] for r in lst]), 2)} | "
          f"{fmt(stats([r['eval']['mean_return'] for r in lst]))} | "
          f"{fmt(stats([r['eval']['success_rate'] for r in lst]), 2)} | "
          f"{', '.join(format(r['eval']['mean_return'], '.1f') for r in lst)} | {paper if paper else '–'} |")
P()

# ---- reading: DIA - DPPO per variant, paired by seed -------------------------------------
P("## DIA against DPPO, paired by seed\n")
P("Per seed, DIA's figure minus DPPO's (same BC policy, seed, config and code path; alpha = 0")
P("reproduces DPPO bit for bit, `FinetuneLoop.AlphaZeroIsDppo`).\n")
P("| variant | train return: DIA - DPPO | eval return: DIA - DPPO | seeds DIA > DPPO (train / eval) |")
P("|---|---|---|---|")
diffs = {}
for v in variants:
    a = {r["seed"]: r for r in runs[(v, "dia")]}
    b = {r["seed"]: r for r in runs[(v, "dppo")]}
    common = [s for s in seeds if s in a and s in b]
    dt = [a[s]["train_last"] - b[s]["train_last"] for s in common]
    de = [a[s]["eval"]["mean_return"] - b[s]["eval"]["mean_return"] for s in common]
    diffs[v] = (stats(dt), stats(de))
    P(f"| {v.upper()} | {fmt(stats(dt))} | {fmt(stats(de))} | {sum(x > 0 for x in dt)}/{len(dt)} / "
      f"{sum(x > 0 for x in de)}/{len(de)} |")
P()
for v in variants:
    (mt, _, ht, nt), (me, _, he, ne) = diffs[v]
    if nt < 2:
        continue
    def verdict(m, h):
        if m - h > 0:
            return "DIA above DPPO (the 95% interval of the paired difference excludes 0)"
        if m + h < 0:
            return "DIA below DPPO (the 95% interval of the paired difference excludes 0)"
        return "no difference shown (the 95% interval of the paired difference contains 0)"
    P(f"- {v.upper()}: train return {verdict(mt, ht)}; eval return {verdict(me, he)}.")
P()

# ---- against the paper: the return ceiling and the route ---------------------------------
# The ceiling comes from OUT/ceiling.txt (dia_avoid_ceiling's output, its command in
# OUT/ceiling.cmd): the best route's return and first success on each side of obstacle 1.
ceiling_txt = os.path.join(out, "ceiling.txt")
best = {}  # "left" / "right" -> (return, first success), routes with >= 5 mm clearance
if os.path.exists(ceiling_txt):
    lines = open(ceiling_txt).read().splitlines()
    for k, line in enumerate(lines):
        for side in ("left", "right"):
            if line.startswith(f"best passing row 1 {side}") and "clearance >= 0.005" in line and k + 1 < len(lines):
                nxt = lines[k + 1]
                best[side] = (float(nxt.split("return")[1].split("|")[0]),
                              int(nxt.split("first success")[1].split("|")[0]))
P("## Against the paper: the return ceiling and the route past obstacle 1\n")
if len(best) == 2:
    (lr, lt), (rr, rt) = best["left"], best["right"]
    P("The highest return our Avoid allows at the policies' action bound (the demonstrations' range,")
    P("0.0125 per step and axis) is measured by `dia_avoid_ceiling` (models/README.md \"Avoid: the return")
    P(f"ceiling\"), with at least 5 mm clearance: **{lr:.0f}** through the left of obstacle 1 (row-1 mode 0,")
    P(f"first success at step {lt}), {rr:.0f} on the right (mode 1, step {rt}). Every demonstration in M1-M3")
    P("passes on the right. The paper's DIA figures (97-99) need the left route, which its appendix says")
    P("DIA finds during fine-tuning; its DPPO figures (94-95) fit the right one.\n")
else:
    lr = float("nan")
    P("The return ceiling has not been measured for this run directory (`OUT/ceiling.txt`, written by")
    P("`dia_avoid_ceiling`; models/README.md \"Avoid: the return ceiling\").\n")
P("Share of the final checkpoints' deterministic eval episodes that pass obstacle 1 on the left, their")
P("mean time to first success (env steps), and the gap of the eval return to the ceiling:\n")
P("| variant | method | episodes left of obstacle 1 | time to first success | eval return | gap to the ceiling |")
P("|---|---|---|---|---|---|")
for v in variants:
    for m in methods_of(v):
        lst = runs[(v, m)]
        if not lst:
            continue
        left = sum(int(r["eval"].get("modes", {}).get("row1", {}).get("0", 0)) for r in lst)
        total = sum(int(r["eval"]["episodes"]) for r in lst)
        ev = stats([r["eval"]["mean_return"] for r in lst])
        gap = f"{lr - ev[0]:.1f}" if not math.isnan(lr) else "–"
        P(f"| {v.upper()} | {LABEL[m]} | {left} of {total} | "
          f"{fmt(stats([r['eval']['mean_time_to_first_success'] for r in lst])).split(' [')[0]} | "
          f"{fmt(ev).split(' [')[0]} | {gap} |")
P()
if os.path.exists(ceiling_txt):
    cmd_file = os.path.join(out, "ceiling.cmd")
    cmd = " ".join(open(cmd_file).read().split()) if os.path.exists(cmd_file) else ""
    P(f"The ceiling and the first seed's checkpoints against it (`{cmd}`):\n" if cmd else
      "The ceiling and the first seed's checkpoints against it:\n")
    P("```")
    P(open(ceiling_txt).read().rstrip())
    P("```\n")

# ---- critic health ---------------------------------------------------------------------
P("## DIA's critics (SPEC 6.1 health), medians over iterations, then mean over seeds\n")
P("| variant | method | q_return_corr | q_sd_ratio | c_B | adv_in_out_corr |")
P("|---|---|---|---|---|---|")
for v in variants:
    for m in methods_of(v):
        if m == "dppo":
            continue
        cells = []
        for k in ("q_return_corr", "q_sd_ratio", "c_b", "adv_in_out_corr"):
            per = [statistics.median(finite([num(r, k) for r in x["rows"]]) or [float("nan")]) for x in runs[(v, m)]]
            cells.append(fmt(stats(per), 2).split(" [")[0])
        P(f"| {v.upper()} | {LABEL[m]} | " + " | ".join(cells) + " |")
P()

# ---- BC --------------------------------------------------------------------------------
P("## The BC policies (deterministic eval, 50 episodes)\n")
P("| variant | return (mean ± sd over episodes) | success | episodes per latched mode (row 1 / row 2 / row 3) |")
P("|---|---|---|---|")
for v in variants:
    b = bc[v]
    if not b:
        continue
    modes = " / ".join(", ".join(f"mode {k}: {n}" for k, n in sorted(b.get("modes", {}).get(row, {}).items()))
                       for row in ("row1", "row2", "row3"))
    P(f"| {v.upper()} | {b['mean_return']:.2f} ± {b['sd_return']:.2f} | {b['success_rate']:.2f} | {modes} |")
P()

# ---- learning curves -------------------------------------------------------------------
P("## Learning curves\n")
P("Train return (exploring sampler) per iteration: mean over seeds, band = min..max over seeds;")
P("the dashed line is the BC policy's deterministic eval.\n")
png = os.path.join(DOCS, "avoid_learning_curves.png")
cols = {"dppo": "#1f77b4", "dia": "#d62728", "gauss": "#2ca02c"}
gp = [f"set terminal pngcairo size {420 * len(variants)},420 noenhanced", f"set output '{png}'",
      f"set multiplot layout 1,{len(variants)}", "set grid", "set key bottom right", "set xlabel 'iteration'",
      "set ylabel 'train return'", "set style fill transparent solid 0.2 noborder"]
for v in variants:
    plots = []
    for m in methods_of(v):
        lst = runs[(v, m)]
        if not lst:
            continue
        dat = os.path.join(out, f"avoid_{v}", f"curve_{m}.dat")
        n = min(len(x["rows"]) for x in lst)
        with open(dat, "w") as f:
            for i in range(n):
                ys = finite([num(x["rows"][i], "train_return") for x in lst])
                f.write(f"{i} {statistics.mean(ys)} {min(ys)} {max(ys)}\n")
        plots.append(f"'{dat}' using 1:3:4 with filledcurves lc rgb '{cols[m]}' notitle")
        plots.append(f"'{dat}' using 1:2 with lines lw 2 lc rgb '{cols[m]}' title '{LABEL[m]}'")
    if bc[v]:
        plots.append(f"{bc[v]['mean_return']} with lines dt 2 lc rgb 'black' title 'BC'")
    if plots:
        gp += [f"set title 'Avoid {v.upper()}, {len(seeds)} seeds'", "plot " + ", ".join(plots)]
gp.append("unset multiplot")
gnuplot("\n".join(gp) + "\n")
if os.path.exists(png):
    P("![learning curves](results/avoid_learning_curves.png)\n")

# ---- path plots ------------------------------------------------------------------------
first = seeds[0]
P(f"## End-effector paths (deterministic, 50 episodes; fine-tuned policies: seed {first})\n")
P("One row per method, one column per variant, as the paper's figure; colour runs along the episode")
P("(`bench/finetune/path_grid.sh`; a plot coloured by row-3 mode where that has not been drawn yet).\n")
P("| method | " + " | ".join(v.upper() for v in variants) + " |")
P("|---|" + "---|" * len(variants))
for m in ["bc", "dppo", "dia", "gauss"]:
    cells = []
    for v in variants:
        d = os.path.join(out, f"avoid_{v}", "bc") if m == "bc" else run_dir(v, m, first)
        # Coloured along the episode (bench/finetune/path_grid.sh) where drawn, else by mode.
        src = os.path.join(d, "paths_time.png")
        if not os.path.exists(src):
            src = os.path.join(d, "paths.png")
        img = publish(src, f"paths_{v}_{m}.png") if (m != "gauss" or v == "m1") else None
        cells.append(f"![{m} {v}]({img})" if img else "–")
    if any(c != "–" for c in cells):
        P(f"| {LABEL[m]} | " + " | ".join(cells) + " |")
P()

# ---- probe -----------------------------------------------------------------------------
probe = os.path.join(out, "probe.txt")
if os.path.exists(probe):
    P(f"## The inner-value probe (paper appendix C), M1 DIA seed {first}, final checkpoint\n")
    P(f"`dia probe --checkpoint {run_dir('m1', 'dia', first)}/checkpoint/policy_51.dia --task avoid "
      "--states 0,5,10,15,20 --chains 16 --seed 0`, then `--shared-latent 5 --seed 0`:\n")
    P("```")
    P(open(probe).read().rstrip())
    P("```\n")
else:
    P("## The inner-value probe\n")
    P("Not run yet: `run_results.sh` runs it (step 3) after every fine-tuning run has finished.\n")

# ---- wall time -------------------------------------------------------------------------
def timing_rows(m):
    rows = []
    for rnd in (1, 2):
        p = os.path.join(out, "timing", f"{m}_r{rnd}", "metrics.csv")
        if os.path.exists(p):
            with open(p) as f:
                rows += list(csv.DictReader(f))[1:]  # after the critic warm-up iteration
    return rows


tr = {m: timing_rows(m) for m in ("dppo", "dia")}
if not (tr["dppo"] and tr["dia"]):
    P("## Wall time per iteration, DIA against DPPO\n")
    P("The timing pass (`run_results.sh` step 4) runs after the study, with nothing else of it running: not run yet.\n")
else:
    P("## Wall time per iteration, DIA against DPPO\n")
    P("Timing pass (`run_results.sh` step 4): M1, shipped thread counts (2), DPPO and DIA alternating")
    P("DPPO, DIA, DPPO, DIA, 4 iterations each from the same BC and seed, nothing else of the study")
    P("running; iterations 1-3 of each.\n")
    P("| method | s/iteration | rollout | advantages | actor+V update | Q + V_k | n |")
    P("|---|---|---|---|---|---|---|")
    mean = {}
    for m in ("dppo", "dia"):
        t = [num(r, "t_total") - num(r, "t_eval") for r in tr[m]]
        mean[m] = statistics.mean(t)
        parts = [statistics.mean([num(r, k) for r in tr[m]]) for k in ("t_rollout", "t_advantage", "t_update", "t_critics")]
        P(f"| {LABEL[m]} | {fmt(stats(t), 2).split(' [')[0]} | " + " | ".join(f"{x:.2f}" for x in parts) + f" | {len(t)} |")
    P(f"\nDIA / DPPO: **{mean['dia'] / mean['dppo']:.2f}** (the paper: 1.02-1.05 on a GPU).\n")
    ftimes = {m: [num(r, "t_total") - num(r, "t_eval") for v in variants for x in runs[(v, m)] for r in x["rows"]]
              for m in ("dppo", "dia")}
    if ftimes["dppo"] and ftimes["dia"]:
        P(f"In the study's own runs (one thread each, two runs side by side): DPPO "
          f"{statistics.mean(ftimes['dppo']):.2f} s, DIA {statistics.mean(ftimes['dia']):.2f} s per iteration, "
          f"ratio {statistics.mean(ftimes['dia']) / statistics.mean(ftimes['dppo']):.2f}.\n")

# The Kitchen study (issue 14) has its own run directory and generator; its section goes last.
for line in kitchen_section():
    P(line)
