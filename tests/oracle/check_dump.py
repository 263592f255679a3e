#!/usr/bin/env python3
"""The authors' DIA update, recomputed with numpy from a run's dump (docs/FINETUNE.md,
"The update's dump") and compared with what dia computed.

An independent implementation of the arithmetic of one iteration, written from the
authors' description of their agent (docs/FINETUNE.md, "DIA: the two recipes"): the TD
targets of every Q epoch, V_k's targets (the copied target Q at the executed chunk, at all
K_ft + 1 positions), the inner GAE along each chain from V_k's values, numpy's population-sd
scale match, and A = A_out + alpha c A_in (or the noise control). The networks themselves
are checked elsewhere (the trainer-vs-runtime parity tests); here the data flow is.

  check_dump.py DUMP_DIR [--run PROGRAM CONFIG]

With --run, first runs `PROGRAM finetune --config CONFIG --dump-dir DUMP_DIR ...` with the
overrides after CONFIG. Exits 0 when every iteration agrees, 1 with the first difference.
"""
import os
import subprocess
import sys

import numpy as np


def load(d):
    arrays, scalars = {}, {}
    with open(os.path.join(d, "manifest.txt")) as f:
        for line in f:
            kind, name, value = line.split()
            if kind == "array":
                a = np.fromfile(os.path.join(d, name + ".f32"), dtype="<f4")
                if a.size != int(value):
                    raise SystemExit(f"{d}/{name}.f32 holds {a.size} values, the manifest says {value}")
                arrays[name] = a.astype(np.float64)
            else:
                scalars[name] = float(value)
    return arrays, scalars


def close(name, got, want, rtol=2e-5, atol=2e-5):
    got, want = np.asarray(got, np.float64), np.asarray(want, np.float64)
    if got.shape != want.shape:
        raise AssertionError(f"{name}: shape {got.shape}, expected {want.shape}")
    err = np.abs(got - want)
    bad = err > atol + rtol * np.abs(want)
    if bad.any():
        i = int(np.argmax(bad))
        raise AssertionError(f"{name}: {int(bad.sum())} of {got.size} differ, first at {i}: {got.flat[i]} vs {want.flat[i]}")


def check(d):
    a, s = load(d)
    B, K, P, E = int(s["B"]), int(s["K"]), int(s["positions"]), int(s["epochs"])
    if P != K + 1:
        raise AssertionError(f"V_k positions {P}, expected K_ft + 1 = {K + 1}")
    mask = 1.0 - a["terminated"]
    for e in range(E):  # y = factor r + gamma (1 - terminated) Qtarget(s', a')
        want = s["reward_factor"] * a["rewards"] + s["gamma"] * mask * a[f"q_next_{e}"]
        close(f"q_targets_{e}", a[f"q_targets_{e}"], want)
    if E > 1 and np.array_equal(a["q_next_0"], a[f"q_next_{E - 1}"]):
        raise AssertionError("every Q epoch saw the same Qtarget(s', a'): a' is not resampled")
    close("vk_targets", a["vk_targets"].reshape(B, P), np.repeat(a["qhat"][:, None], P, axis=1))
    v = a["vk_values"].reshape(B, P)
    a_in = np.zeros((B, K))
    run = np.zeros(B)
    for k in reversed(range(K)):  # delta_k = V_{k+1} - V_k, lambda_in-weighted, no discount
        run = (v[:, k + 1] - v[:, k]) + s["lambda_in"] * run
        a_in[:, k] = run
    close("a_in", a["a_in"].reshape(B, K), a_in, rtol=1e-4, atol=1e-5)
    a_out = a["outer_advantages"]
    c = (np.std(a_out) + 1e-8) / (np.std(a["a_in"]) + 1e-8)
    close("c", s["c"], c, rtol=1e-5)
    if s["noise"]:
        n = a["noise"].reshape(B, K)
        close("sd(noise)", np.std(n), c * np.std(a["a_in"]), rtol=1e-4)
        want = a_out[:, None] + s["alpha"] * n
    else:
        want = a_out[:, None] + s["alpha"] * s["c"] * a["a_in"].reshape(B, K)
    close("advantages", a["advantages"].reshape(B, K), want, rtol=1e-5, atol=1e-5)


def main(argv):
    dump = argv[1]
    if len(argv) > 2 and argv[2] == "--run":
        cmd = [argv[3], "finetune", "--quiet", "--no-plot", "--dump-dir", dump, "--config"] + argv[4:]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    itrs = sorted(x for x in os.listdir(dump) if x.startswith("itr_"))
    if not itrs:
        raise SystemExit(f"{dump}: no itr_* directories")
    for x in itrs:
        try:
            check(os.path.join(dump, x))
        except AssertionError as e:
            print(f"{x}: {e}")
            return 1
    print(f"the authors' update agrees in {len(itrs)} iterations ({dump})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
