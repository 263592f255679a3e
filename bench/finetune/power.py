#!/usr/bin/env python3
"""How many seeds a paired DIA-vs-DPPO comparison needs (docs/RESULTS.md, "Power").

Monte Carlo power of the two-sided paired t-test at level alpha: per seed the difference
DIA - DPPO is drawn from N(gap, sd^2); power is the fraction of simulated studies whose
t statistic exceeds the critical value. gap is the paper's Avoid effect (M1 99.4 - 94.5 =
4.9 return), sd the spread of paired differences our 5-seed studies measured (docs/RESULTS.md:
3.2 to 4.5 across M1-M3).

  power.py [--gap 4.9] [--sd 3.2 4.5] [--alpha 0.05] [--target 0.8] [--sims 20000]
"""
import argparse

import numpy as np


def t_critical(df, alpha, rng, draws=400000):
    # The t distribution's two-sided quantile by simulation (no scipy on a minimal Debian).
    t = rng.standard_normal(draws) / np.sqrt(rng.chisquare(df, draws) / df)
    return float(np.quantile(np.abs(t), 1 - alpha))


def power(n, gap, sd, alpha, sims, rng):
    d = rng.normal(gap, sd, size=(sims, n))
    t = d.mean(axis=1) / (d.std(axis=1, ddof=1) / np.sqrt(n))
    return float(np.mean(np.abs(t) > t_critical(n - 1, alpha, rng)))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--gap", type=float, default=4.9)
    p.add_argument("--sd", type=float, nargs="+", default=[3.2, 4.5])
    p.add_argument("--alpha", type=float, default=0.05)
    p.add_argument("--target", type=float, default=0.8)
    p.add_argument("--sims", type=int, default=20000)
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args()
    rng = np.random.default_rng(a.seed)
    print(f"paired t-test, two-sided alpha {a.alpha}, effect {a.gap} return")
    print("| seeds | " + " | ".join(f"power, sd {s}" for s in a.sd) + " |")
    print("|---|" + "---|" * len(a.sd))
    need = {}
    for n in range(3, 16):
        row = [power(n, a.gap, s, a.alpha, a.sims, rng) for s in a.sd]
        for s, pw in zip(a.sd, row):
            if pw >= a.target and s not in need:
                need[s] = n
        print(f"| {n} | " + " | ".join(f"{pw:.2f}" for pw in row) + " |")
    for s in a.sd:
        print(f"sd {s}: {need.get(s, '>15')} seeds reach power {a.target}")


if __name__ == "__main__":
    main()
