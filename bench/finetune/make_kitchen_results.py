#!/usr/bin/env python3
"""Writes the Kitchen section of the results (stdout: docs/results/kitchen.md) and its figures
(docs/results/kitchen_*.png) from the run directory of bench/finetune/run_kitchen.sh.

Usage: make_kitchen_results.py OUT "42 43 44"
Every figure is read from the run files; only the paper's numbers (its Kitchen table and
text) are typed in, labelled as the paper's. Runs that have not reached the paper's 600
iterations are reported at the iterations they have, and DPPO and DIA are compared only at
an iteration both runs have reached.
"""
import csv
import json
import math
import os
import shutil
import statistics
import subprocess
import sys

out, seeds = sys.argv[1], sys.argv[2].split()
first = seeds[0]
VARIANTS = ["mixed", "partial", "complete"]
TITLE = {"mixed": "Mixed", "partial": "Partial", "complete": "Complete"}
# The paper's Kitchen results: subtasks completed (Table "Final performance") and, from its
# text, full-task success on Mixed (BC 0%, DPPO 0%, DIA 69%). None = not given.
PAPER = {"complete": (3.99, 3.97, None, None), "partial": (3.30, 3.79, None, None),
         "mixed": (3.00, 3.71, 0.0, 0.69)}
N_ITR = 600
MILESTONE = 200  # run_kitchen.sh's STOP_AT default: the study's primary comparison
LEVELS = (0.5, 0.75)  # "how fast": full-task success levels, round figures either side of the paper's 69% on Mixed
WINDOW = 10  # train-mode figures: mean over the last WINDOW iterations up to the compared one
DOCS = os.path.join("docs", "results")
# The learning curves' data file: one row per iteration, these columns in this order.
CURVE_COLUMNS = ["itr", "eval_return", "train_return_pooled", "train_episodes_pooled", "eval_success_percent"]
os.makedirs(DOCS, exist_ok=True)


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def rows_of(run):
    try:
        with open(os.path.join(run, "metrics.csv")) as f:
            return list(csv.DictReader(f))
    except OSError:
        return []


def num(r, k):
    x = r.get(k, "")
    return float("nan") if x in ("", "NaN", "nan", None) else float(x)


def run_dir(v, m, s, root=None):
    return os.path.join(root or out, v, f"{m}_s{s}")


def window_pooled(rows, k):
    """The train episodes of iterations k-WINDOW+1..k pooled: (return, success, episodes).
    A row's train figures are means over its `train_episodes`, the episodes that started and
    ended in that iteration (DPPO's semantics, docs/FINETUNE.md "Metrics"). With
    env.reset_at_iteration false, an env whose episode ended early (all four targets, or a bad
    state) is out of step with the iterations from then on, and its episodes straddle them: the
    count falls as the policy improves, so the figures are weighted by it. Since a full
    episode (280 steps) is as long as an iteration, an env out of step completes a counted
    episode only if it ends early: the pooled figures are biased towards success."""
    n = ret = succ = 0.0
    for r in rows[max(0, k - WINDOW + 1):k + 1]:
        e = num(r, "train_episodes")
        if math.isnan(e) or e <= 0:
            continue
        n += e
        ret += e * num(r, "train_return")
        succ += e * num(r, "train_success")
    return (ret / n, succ / n, int(n)) if n else (float("nan"), float("nan"), 0)


def train_cell(rows, k):
    """'return / success (n ep.)' of the pooled train episodes up to iteration k."""
    if not rows:
        return "–"
    r, s, n = window_pooled(rows, k)
    return f"{f2(r)} / {f2(s, True)} ({n} ep.)"


def last_eval(rows):
    """'return / success at k' of the last periodic deterministic evaluation."""
    ev = [r for r in rows if not math.isnan(num(r, "eval_return"))]
    if not ev:
        return "–"
    r = ev[-1]
    return f"{f2(num(r, 'eval_return'))} / {f2(num(r, 'eval_success'), True)} at {r['itr']}"


def evals_curve(rows):
    """[(iteration, success)] of the periodic deterministic evaluations."""
    return [(int(r["itr"]), num(r, "eval_success")) for r in rows if not math.isnan(num(r, "eval_success"))]


def first_reach_iteration(curve, level, horizon):
    """The first evaluated iteration <= horizon whose full-task success is >= level, or None."""
    hit = [i for i, sr in curve if i <= horizon and sr >= level]
    return hit[0] if hit else None


def reach_cell(hit, horizon):
    """A first_reach_iteration result as a table cell: the iteration, or 'not by <horizon>'."""
    return f"not by {horizon}" if hit is None else str(hit)


def mean_reach(hits, horizon):
    """The seeds' mean first iteration at a level if every seed reached it by the horizon;
    otherwise how many did, since a mean over the seeds that reached it would flatter."""
    got = [h for h in hits if h is not None]
    if len(got) == len(hits):
        return f"{statistics.mean(got):.0f}"
    return f"{len(got)} of {len(hits)} by {horizon}"


def f2(x, pct=False):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    return f"{100 * x:.0f}%" if pct else f"{x:.2f}"


def seed_mean(figures):
    """The mean over seeds of (return, success) pairs, each with its standard deviation over
    the seeds: the spread between seeds, which one seed's 100 episodes cannot show."""
    r = [x for x, _ in figures]
    sr = [y for _, y in figures]
    return (f"{statistics.mean(r):.2f} ± {statistics.stdev(r):.2f} "
            f"({100 * statistics.mean(sr):.0f}% ± {100 * statistics.stdev(sr):.0f})")


def provenance():
    """{run path relative to the study's directory: (commit, start time)}. The file names each
    run by the directory it had then, which a restored study's (bench/results) is not: the
    relative path starts at the first component that names a variant or a pilot directory."""
    lines = {}
    roots = set(VARIANTS) | {"bc_tuning", "pilot_bc300"}
    try:
        with open(os.path.join(out, "provenance.txt")) as f:
            for line in f:
                p = line.split()
                if len(p) >= 3:
                    parts = os.path.normpath(p[0]).split(os.sep)
                    i = next((k for k, c in enumerate(parts) if c in roots), None)
                    key = os.path.join(*parts[i:]) if i is not None else os.path.relpath(p[0], out)
                    lines[key] = (p[1], p[2])
    except OSError:
        pass
    return lines


def evals_of(run):
    """{tag: eval json} for eval_*.json in a run or BC directory."""
    res = {}
    try:
        names = os.listdir(run)
    except OSError:
        return res
    for n in names:
        if n.startswith("eval_") and n.endswith(".json"):
            j = load_json(os.path.join(run, n))
            if j:
                res[n[5:-5]] = j
    return res


def seconds(rows):
    """Median wall time per iteration without the periodic evaluation, and the critics' median.
    The median, not the mean: a run paused (SIGSTOP) between sessions counts the whole pause in
    the iteration it interrupted (Complete DIA seed 42's iteration 49: 1469 s)."""
    t = [num(r, "t_total") - num(r, "t_eval") for r in rows]
    c = [num(r, "t_critics") for r in rows]
    return f"{statistics.median(t):.1f} ({statistics.median(c):.1f})" if rows else "–"


def diverged(run):
    try:
        with open(run + ".log", errors="replace") as f:
            return sum("MuJoCo warning" in line for line in f)
    except OSError:
        return "–"


def snap_iter(tag):
    return int(tag[3:]) if tag.startswith("itr") and tag[3:].isdigit() else (N_ITR if tag == "final" else -1)


prov = provenance()
p = print
p("# Kitchen: BC, DPPO and DIA on Complete, Partial and Mixed (issue 14)")
p()
p("Written by `bench/finetune/make_kitchen_results.py` from the run directory of "
  "`bench/finetune/run_kitchen.sh` (which also holds the protocol). The task, the scripted "
  "demonstrations and the metrics: models/README.md \"Kitchen\". **Return = target subtasks "
  "completed (0-4); success = full-task success (all four targets).**")
p()
p("Protocol: the shipped `configs/kitchen_*/ft_{dppo,dia}.yaml` (the paper's Kitchen settings, "
  "600 iterations of 40 envs x 70 decisions, DIA with the frozen Q defaults; where the paper is "
  "silent, DPPO's own Kitchen configs: actor lr 1e-4 throughout, envs not reset at each "
  "iteration); one BC policy per variant shared by every method and seed (DPPO's own Kitchen "
  "pre-training: 3000 epochs, lr 1e-3 on one cosine cycle to 1e-4). The study goes in "
  "milestones (`STOP_AT`, fixed on 2026-12-17 before any Mixed or Partial run had started, for "
  f"compute alone): every run pauses at iteration {MILESTONE}, the primary comparison, until all "
  f"variants and seeds have reached it; then every run continues to {N_ITR}. Evaluations: `dia eval` with the exploring sampler "
  "(min std 0.1, the fine-tuning's), 100 episodes, seed 0, for every policy. During fine-tuning, every run also evaluates itself "
  "every 10 iterations (`train.val_freq`): 40 episodes from the same start states, deterministic "
  "sampler, before that iteration's update (the *eval* curve). *Train* figures are the "
  "fine-tuning's own exploring-sampler episodes that started and ended in an iteration (DPPO's "
  f"semantics), pooled over the last {WINDOW} iterations, with their number: since envs are not "
  "reset at each iteration, an env whose episode ends early (all four targets done, or a bad "
  "state) is out of step with the iterations from then on, so fewer episodes count as the "
  "policy improves, from 40 per iteration at the start. And those that count are biased towards "
  "success: an iteration is 70 decisions x 4 steps, the 280 steps of a full episode, so an env out "
  "of step completes a counted episode only if it ends early, which a failure does not (only a "
  "bad state ends one early). Late in a run the *train* figures are therefore close to 100% by "
  "construction; the *eval* curve and the `dia eval` figures are the ones to compare.")
p()
if os.path.exists(os.path.join(DOCS, "kitchen_protocol1.md")):
    p("An earlier protocol, with BC after DPPO's robomimic recipe (8000 epochs at lr 1e-4) and "
      "fine-tuning with an actor lr decaying to 1e-5 and envs reset at each iteration, reached "
      "the milestone on Mixed seed 42 only before its machine, and with it its run directory, "
      "was gone; it is kept as run, apart from this study, in "
      "[kitchen_protocol1.md](kitchen_protocol1.md). Its BC completed 1.33 of Mixed's targets "
      "against 2.28 in the demonstrations; the protocol changed to DPPO's own Kitchen configs, "
      "which the first one had missed, before any run of this one started.")
    p()

# 2. Demonstrations and BC.
p("## Demonstrations and BC")
p()
p("Demonstrations replayed: the target subtasks per episode of the dataset's own episodes "
  "replayed in the env (`dia plot-flow --dataset`), the level BC imitates.")
p()
p("| variant | demonstrations (dia demos) | demonstrations replayed: target subtasks | BC: return (subtasks) | BC: full-task success | BC commit |")
p("|---|---|---|---|---|---|")
for v in VARIANTS:
    d = os.path.join(out, v)
    stats = ""
    try:
        with open(os.path.join(d, "demos.txt")) as f:
            lines = f.read().splitlines()
        stats = "; ".join(x.strip() for x in lines[1:4])
    except OSError:
        pass
    ev = evals_of(os.path.join(d, "bc")).get("final")
    c, _ = prov.get(os.path.join(v, "bc"), ("?", "?"))
    replayed = "–"
    try:
        with open(os.path.join(d, "flow_demos.txt")) as f:
            for line in f:
                if "target subtasks completed:" in line:
                    replayed = line.split(":")[1].split()[0]
    except OSError:
        pass
    if not ev:  # not evaluated yet: how far its training is
        try:
            with open(os.path.join(d, "bc", "metrics.csv")) as f:
                last = list(csv.DictReader(f))[-1]["epoch"]
            c = f"{c}, training: epoch {last}"
        except (OSError, IndexError, KeyError):
            c = "not started"
    p(f"| {TITLE[v]} | {stats or '–'} | {replayed} | {f2(ev['mean_return']) if ev else '–'} | "
      f"{f2(ev['success_rate'], True) if ev else '–'} | {c} |")
p()

# 2b. BC tuning arms (OUT/bc_tuning/NAME: a BC run and its eval_final.json), if any: every arm
# run, next to the protocol's BC above.
tuning = os.path.join(out, "bc_tuning")
if os.path.isdir(tuning):
    p("BC tuning arms (not the protocol's BC; every arm run is listed):")
    p()
    p("| arm | epochs | final loss | return (subtasks) | full-task success | commit |")
    p("|---|---|---|---|---|---|")
    for name in sorted(os.listdir(tuning)):
        d = os.path.join(tuning, name)
        if not os.path.isdir(d):
            continue
        ev = evals_of(d).get("final")
        epochs, loss = "?", "?"
        try:
            with open(os.path.join(d, "config.yaml")) as f:
                for line in f:
                    if line.strip().startswith("n_epochs:"):
                        epochs = line.split(":")[1].strip()
            with open(os.path.join(d, "metrics.csv")) as f:
                loss = f"{float(list(csv.DictReader(f))[-1]['loss']):.4f}"
        except (OSError, IndexError, KeyError, ValueError):
            pass
        c, _ = prov.get(os.path.join("bc_tuning", name), ("?", "?"))
        p(f"| {name} | {epochs} | {loss} | {f2(ev['mean_return']) if ev else '–'} | "
          f"{f2(ev['success_rate'], True) if ev else '–'} | {c} |")
    p()

def fine_tuning(root, title, bc_dir, tag):
    """The runs under `root` (OUT/<variant>/<method>_s<seed>): progress, DPPO against DIA,
    completion flows and learning curves. bc_dir(v): the BC they started from."""
    # 1. Progress: how far each run is.
    p(f"## {title}: runs")
    p()
    p("Diverged: MuJoCo's bad-state warnings in the run's log; each ended its episode there "
      "(models/README.md \"Kitchen\"), against 40 envs x 280 steps per iteration. Wall time: one "
      "trainer and one env thread per run, two runs side by side (load in `study.log` below); "
      "its median per iteration, without the periodic evaluation, since a run paused between "
      "sessions counts the pause in the iteration it interrupted.")
    p()
    p("| variant | run | iterations done (of 600) | commit | started (UTC) | train return / success, last 10 iterations (episodes) | "
      "last eval (deterministic, 40 episodes): return / success | diverged | s/iteration (critics) |")
    p("|---|---|---|---|---|---|---|---|---|")
    curves = {}
    for v in VARIANTS:
        for s in (seeds if v == "mixed" else [first]):
            for m in ["dppo", "dia"]:
                run = run_dir(v, m, s, root)
                rows = rows_of(run)
                if not rows:
                    continue
                curves[(v, m, s)] = rows
                k = len(rows) - 1
                c, t = prov.get(os.path.relpath(run, out), ("?", "?"))
                p(f"| {TITLE[v]} | {m.upper()} seed {s} | {len(rows)} | {c} | {t} | "
                  f"{train_cell(rows, k)} | {last_eval(rows)} | "
                  f"{diverged(run)} | {seconds(rows)} |")
    if not curves:
        p("| (no fine-tuning run has started: they wait for the BC above) | | | | | | | | |")
    p()

    # 3. DPPO against DIA at the last iteration both have a checkpoint evaluated at.
    p(f"## {title}: DPPO against DIA")
    p()
    p("At iteration k, the largest at which both methods of a seed have a `dia eval` snapshot "
      "(k = 600 is the paper's final iteration). Train figures: pooled over iterations k-9..k, as above. "
      "Where several seeds are compared at the same k, a row gives their mean, ± the standard "
      "deviation over the seeds.")
    p()
    p("| variant | seed | k | BC return (success) | DPPO eval return (success) | DIA eval return (success) | "
      "DPPO train | DIA train | paper at 600: DPPO, DIA (success) |")
    p("|---|---|---|---|---|---|---|---|---|")
    flows = []
    for v in VARIANTS:
        bc = evals_of(bc_dir(v)).get("final")
        bcs = f"{f2(bc['mean_return'])} ({f2(bc['success_rate'], True)})" if bc else "–"
        pd, pa, sd, sa = PAPER[v]
        paper = f"{pd:.2f}, {pa:.2f}" + (f" ({sd:.0%}, {sa:.0%})" if sd is not None else "")
        by_k = {}  # k -> the seeds compared there: [(seed, {method: (return, success)})]
        for s in (seeds if v == "mixed" else [first]):
            e = {m: evals_of(run_dir(v, m, s, root)) for m in ["dppo", "dia"]}
            common = sorted(set(e["dppo"]) & set(e["dia"]), key=snap_iter)
            if not common:
                continue
            snap = common[-1]
            k = snap_iter(snap)
            figs = {m: (e[m][snap]["mean_return"], e[m][snap]["success_rate"]) for m in ["dppo", "dia"]}
            cells = [f"{f2(figs[m][0])} ({f2(figs[m][1], True)})" for m in ["dppo", "dia"]]
            trains = []
            for m in ["dppo", "dia"]:
                rows = curves.get((v, m, s), [])
                kk = min(k, len(rows) - 1)
                trains.append(train_cell(rows, kk))
            p(f"| {TITLE[v]} | {s} | {k} | {bcs} | {cells[0]} | {cells[1]} | {trains[0]} | {trains[1]} | {paper} |")
            by_k.setdefault(k, []).append((s, figs))
            if s == first:
                flows.append((v, s, snap))
        for k, compared in sorted(by_k.items()):
            if len(compared) > 1:
                cells = [seed_mean([c[m] for _, c in compared]) for m in ["dppo", "dia"]]
                names = ", ".join(s for s, _ in compared)
                p(f"| {TITLE[v]} | **mean of seeds {names}** | {k} | {bcs} | {cells[0]} | {cells[1]} | – | – | {paper} |")
    if not flows:
        p("| (no seed has both methods evaluated at a common iteration yet: `run_kitchen.sh` with "
          "STAGE=snapshot makes them) | | | | | | | | |")
    p()

    # 3b. How fast: the first periodic evaluation to reach a success level, on a common horizon.
    pairs = [(v, s) for v in VARIANTS for s in (seeds if v == "mixed" else [first])
             if all(evals_curve(curves.get((v, m, s), [])) for m in ["dppo", "dia"])]
    if pairs:
        p(f"## {title}: how fast")
        p()
        p("The first periodic deterministic evaluation (every 10 iterations, 40 episodes) at which "
          f"full-task success reached {LEVELS[0]:.0%} and {LEVELS[1]:.0%}, for each seed whose DPPO and "
          "DIA runs have both started, up to the last iteration both have evaluated (the horizon), so "
          "that neither is credited with iterations the other has not run. One 40-episode evaluation "
          "has a standard error of up to 8 points, so a single crossing is noisy; the seeds together say more. "
          "Where several seeds share a horizon, a row gives their mean iteration at each level, if "
          "every one of them reached it, else how many did.")
        p()
        p("| variant | seed | horizon | " + " | ".join(f"{m} >= {lv:.0%}" for m in ["DPPO", "DIA"] for lv in LEVELS) + " |")
        p("|---|---|---|---|---|---|---|")
        for v in VARIANTS:  # a variant's seed rows, then its mean rows, then the next variant
            by_horizon = {}  # horizon -> [(seed, [first iteration or None per cell])]
            for s in [s for vv, s in pairs if vv == v]:
                c = {m: evals_curve(curves[(v, m, s)]) for m in ["dppo", "dia"]}
                horizon = min(c[m][-1][0] for m in c)
                hits = [first_reach_iteration(c[m], lv, horizon) for m in ["dppo", "dia"] for lv in LEVELS]
                p(f"| {TITLE[v]} | {s} | {horizon} | " + " | ".join(reach_cell(h, horizon) for h in hits) + " |")
                by_horizon.setdefault(horizon, []).append((s, hits))
            for horizon, group in by_horizon.items():
                if len(group) > 1:
                    names = ", ".join(s for s, _ in group)
                    cells = [mean_reach([h[i] for _, h in group], horizon) for i in range(2 * len(LEVELS))]
                    p(f"| {TITLE[v]} | **mean of seeds {names}** | {horizon} | " + " | ".join(cells) + " |")
        p()

    # 4. Completion flows: BC, DPPO and DIA of the first seed at the compared iteration.
    if flows:
        p(f"## {title}: subtask-completion flow")
        p()
        p("The paper's figure \"Ordered subtask-completion flow\": bar k splits the episodes by the "
          "subtask they completed k-th (* = a target; grey: fewer than k). The demonstrations "
          "(replayed in the env, `dia plot-flow --dataset`), then BC, DPPO and DIA on the 100 "
          "evaluation episodes above (`dia eval --flow-png`).")
        p()
        for v, s, snap in flows:
            figs = [("demos", os.path.join(out, v, "flow_demos.png")),
                    ("BC", os.path.join(bc_dir(v), "flow_final.png"))]
            figs += [(m.upper(), os.path.join(run_dir(v, m, s, root), f"flow_{snap}.png")) for m in ["dppo", "dia"]]
            line = []
            for name, src in figs:
                if os.path.exists(src):
                    dst = f"kitchen{tag}_flow_{v}_{name.lower()}.png"
                    shutil.copyfile(src, os.path.join(DOCS, dst))
                    line.append(f"![{TITLE[v]} {name}]({dst})")
            p(f"**{TITLE[v]}**, seed {s}, DPPO and DIA at {snap}:")
            p()
            p(" ".join(line))
            p()

    # 5. Learning curves: the periodic deterministic evaluation, and the pooled train episodes.
    # One column per variant (their returns are not comparable across variants), one colour
    # family per method (blue DPPO, red DIA) and one shade per seed, so that ten runs stay legible.
    if curves:
        dat = os.path.join(DOCS, f"kitchen{tag}_curves.dat")
        index = {}  # (v, m, s) -> its data block in dat
        with open(dat, "w") as f:
            for key, rows in sorted(curves.items()):
                f.write("# {} {} {}: ".format(*key) + " ".join(CURVE_COLUMNS) + "\n")
                for i, r in enumerate(rows):
                    tr, _, n = window_pooled(rows, i)
                    row = {"itr": r["itr"], "eval_return": num(r, "eval_return"),
                           "train_return_pooled": tr, "train_episodes_pooled": n,
                           "eval_success_percent": 100 * num(r, "eval_success")}
                    f.write(" ".join(str(row[c]) for c in CURVE_COLUMNS) + "\n")
                f.write("\n\n")
                index[key] = len(index)
        png = os.path.join(DOCS, f"kitchen{tag}_learning_curves.png")
        shown = [v for v in VARIANTS if any(k[0] == v for k in curves)]
        xmax = max(len(rows) for rows in curves.values())  # every panel on one axis
        shades = {"dppo": ["#08306b", "#2171b5", "#6baed6"], "dia": ["#67000d", "#cb181d", "#fb6a4a"]}
        seed_order = {s: i for i, s in enumerate(seeds)}

        # How each plotted column is drawn: the periodic evaluations as joined points, the
        # pooled train return (every iteration) as a line. gnuplot counts columns from 1.
        eval_return, train_return, eval_success = (
            CURVE_COLUMNS.index(c) + 1 for c in ("eval_return", "train_return_pooled", "eval_success_percent"))
        style_of = {eval_return: "linespoints pt 7 ps 0.5", eval_success: "linespoints pt 7 ps 0.5",
                    train_return: "lines"}

        def plot(v, col):
            lines = []
            for (vv, m, s), i in sorted(index.items(), key=lambda kv: (kv[0][1], seed_order[kv[0][2]])):
                if vv == v:
                    style = style_of[col]
                    shade = shades[m][seed_order[s] % len(shades[m])]
                    lines.append(f"'{dat}' index {i} using 1:{col} with {style} lw 2 "
                                 f"lc rgb '{shade}' title '{m.upper()} s{s}'")
            return "plot " + ", ".join(lines) + "\n"
        # `set datafile missing NaN` skips the rows without an evaluation, so the eval points
        # (every val_freq iterations) are joined into one line.
        # Three rows: eval return, eval full-task success (the paper's curves are success rates,
        # and "how fast" below is read from them), train return.
        gp = ("set terminal pngcairo size " + str(max(640, 480 * len(shown))) + ",1200 noenhanced\n"
              f"set output '{png}'\nset multiplot layout 3,{len(shown)} columnsfirst\n"
              f"set xlabel 'iteration'\nset xrange [0:{xmax}]\n"
              "set key bottom right\nset grid\nset datafile missing NaN\n")
        for v in shown:
            gp += (f"set title '{TITLE[v]}: eval, deterministic (40 episodes)'\n"
                   "set yrange [0:4]\nset ylabel 'eval return (subtasks)'\n" + plot(v, eval_return) +
                   f"set title '{TITLE[v]}: eval, deterministic (40 episodes)'\n"
                   "set yrange [0:100]\nset ylabel 'eval full-task success (%)'\n" + plot(v, eval_success) +
                   f"set title '{TITLE[v]}: train, exploring (last {WINDOW} iterations pooled)'\n"
                   "set yrange [0:4]\nset ylabel 'train return (subtasks)'\n" + plot(v, train_return))
        gp += "unset multiplot\n"
        subprocess.run(["gnuplot"], input=gp.encode(), check=False)
        os.remove(dat)
        p(f"## {title}: learning curves")
        p()
        p("Every run against the iteration, one column per variant "
          "(blues DPPO, reds DIA, one shade per seed). Top and middle: the run's own "
          "deterministic evaluation every 10 iterations (40 episodes), its return (target subtasks "
          "completed) and its full-task success; bottom: the return of its exploring-sampler "
          f"training episodes pooled over the last {WINDOW} iterations (fewer as the runs go on, see "
          "the protocol; the runs table gives their number).")
        p()
        p(f"![Kitchen learning curves](kitchen{tag}_learning_curves.png)")
        p()



fine_tuning(out, "Study", lambda v: os.path.join(out, v, "bc"), "")


def demo_orders(v):
    """(distinct completion orders, demonstrations of the most frequent) from flow_demos.txt."""
    try:
        with open(os.path.join(out, v, "flow_demos.txt")) as f:
            lines = f.read().splitlines()
    except OSError:
        return None
    for i, line in enumerate(lines):
        if "distinct orders" in line and i + 1 < len(lines):
            return int(line.split()[0]), int(lines[i + 1].split()[0])
    return None


def latest_success(v, m):
    """(iteration, eval success) of the first seed's latest `dia eval` snapshot of method m."""
    e = evals_of(run_dir(v, m, first))
    tags = sorted((t for t in e if snap_iter(t) >= 0), key=snap_iter)
    return (snap_iter(tags[-1]), e[tags[-1]]["success_rate"]) if tags else None


# 5. Where this study differs from the paper's, with the figures that show what follows.
p("## Where this study differs from the paper's")
p()
p("- **Embodiment** (models/README.md \"Kitchen\"): a floating two-finger gripper with a 4-D "
  "action (position deltas and grip) for D4RL's 7-DoF Franka with 9 joint velocities; a 29-D "
  "observation for D4RL's 60; no hinge cabinet (no target set uses it).")
p("- **Actor**: DPPO's Kitchen actor first encodes the observation with an MLP "
  "(`cond_mlp_dims: [128, 32]`); dia's trainer has no trainable observation encoder, so the "
  "29-D observation enters the [256]^3 MLP directly, as in dia's other tasks.")
orders = demo_orders("mixed")
bc = evals_of(os.path.join(out, "mixed", "bc")).get("final")
dppo = latest_success("mixed", "dppo")
if orders:
    p(f"- **Demonstrations**: scripted, not teleoperated. The play-like sets draw each "
      f"demonstration's targets and their order at random, and every subtask starts and ends at "
      f"the same travel height, so any demonstrated subtask can follow any other: Mixed's "
      f"demonstrations complete their subtasks in {orders[0]} distinct orders, none in more than "
      f"{orders[1]} demonstrations.")
if bc and dppo and (bc["success_rate"] > 0 or dppo[1] > 0):  # the paper has 0% for both
    p(f"- **What follows**: recombining demonstrated subtasks is easier here than on D4RL's "
      f"Mixed. Our Mixed BC completes all four targets in {f2(bc['success_rate'], True)} of its "
      f"evaluation episodes (paper: 0%), and DPPO, seed {first}, in {f2(dppo[1], True)} at iteration "
      f"{dppo[0]} (paper: 0% at 600). The paper's Mixed finding, that DIA recombines subtasks "
      f"where DPPO does not, cannot show as such on this scene; what it can test is how fast and how "
      f"far each method recombines, which the tables and curves above compare.")
p()
pilot = os.path.join(out, "pilot_bc300")
if os.path.isdir(pilot):
    p("The pilot: the same fine-tuning configs started from the 300-epoch BC policies "
      "(OUT/bc_tuning/<variant>_e300), run before the BC was found undertrained; stopped when "
      "the protocol's BC changed, and kept as run.")
    p()
    fine_tuning(pilot, "Pilot (300-epoch BC)", lambda v: os.path.join(out, "bc_tuning", f"{v}_e300"), "_pilot")

p("## Commands")
p()
p("The study and this report, run from the checkout. The runner is resumable: on the machine "
  "that holds `runs/kitchen`, the same command continues a stopped study; on a new machine, "
  "`STAGE=restore` first brings the archived runs (bench/results/kitchen) back into it.")
p()
p("```sh")
p("bash scripts/install-deps.sh && bash scripts/build.sh build-study")
p("OUT=runs/kitchen STAGE=restore bash bench/finetune/run_kitchen.sh build-study  # a new machine only")
p("OUT=runs/kitchen bash bench/finetune/run_kitchen.sh build-study              # every run to the milestone, iteration 200")
p("OUT=runs/kitchen STOP_AT=600 bash bench/finetune/run_kitchen.sh build-study  # then on to the paper's 600")
p(f"python3 bench/finetune/make_kitchen_results.py runs/kitchen \"{' '.join(seeds)}\" > docs/results/kitchen.md")
p("python3 bench/finetune/make_results.py --kitchen-only < docs/RESULTS.md > /tmp/R.md && mv /tmp/R.md docs/RESULTS.md")
p("```")
p()
# The runner prints its own step commands (STAGE=commands), so that these cannot drift from it.
runner = os.path.join(os.path.dirname(os.path.abspath(__file__)), "run_kitchen.sh")
steps = subprocess.run(["bash", runner], env=dict(os.environ, STAGE="commands"),
                       capture_output=True, text=True)
if steps.returncode != 0 or not steps.stdout.strip():
    sys.exit(f"make_kitchen_results.py: STAGE=commands {runner} failed: {steps.stderr.strip()}")
p("What the runner runs for each step, as `STAGE=commands bash bench/finetune/run_kitchen.sh` "
  "prints it: `<V>` is the variant, `<M>` the method, `<S>` the seed and `<K>` the evaluated "
  "iteration (200 at the milestone; at the end, `policy_600.dia` and the tag `final`); `<TASK>` is "
  "`kitchen_mixed` for Mixed, whose target set differs, else `kitchen`. A stopped BC or "
  "fine-tuning run continues with its `--resume` line, and an evaluation's JSON is renamed "
  "from `.tmp` once it is complete.")
p()
p("```sh")
for line in steps.stdout.splitlines():
    p(line)
p("```")
p()

p("## Load")
p()
p("`OUT/study.log` records the load average as every step ends:")
p()
p("```")
try:
    with open(os.path.join(out, "study.log")) as f:
        for line in f.read().splitlines()[-30:]:
            p(line.replace(out, "OUT"))
except OSError:
    p("(no study.log)")
p("```")
