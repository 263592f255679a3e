#!/usr/bin/env python3
"""The authors' DIA update, recomputed with numpy from a run's dump (docs/FINETUNE.md,
"The update's dump") and compared with what dia computed.

An independent implementation of the arithmetic of one iteration, written from the
authors' description of their agent (docs/FINETUNE.md, "DIA: the two recipes"): the TD
targets of every Q epoch, V_k's targets (the copied target Q at the executed chunk, at all
K_ft + 1 positions), the inner GAE along each chain from V_k's values, numpy's population-sd
scale match, and A = A_out + alpha c A_in (or the noise control); and the networks: the Q
heads and V_k evaluated in float64 from their dumped weights at the dumped inputs.

  check_dump.py DUMP_DIR [--run PROGRAM CONFIG]

With --run, first runs `PROGRAM finetune --config CONFIG --dump-dir DUMP_DIR ...` with the
overrides after CONFIG. Exits 0 when every iteration agrees, 1 with the first difference.
"""
import math
import os
import subprocess
import sys

import numpy as np


def load(d):
    arrays, scalars, names = {}, {}, {}
    with open(os.path.join(d, "manifest.txt")) as f:
        for line in f:
            kind, name, value = line.split()
            if kind == "array":
                a = np.fromfile(os.path.join(d, name + ".f32"), dtype="<f4")
                if a.size != int(value):
                    raise SystemExit(f"{d}/{name}.f32 holds {a.size} values, the manifest says {value}")
                arrays[name] = a.astype(np.float64)
            elif kind == "name":
                names[name] = value
            else:
                scalars[name] = float(value)
    return arrays, scalars, names


# The critics, evaluated in float64 from their dumped weights (docs/TRAINER.md, networks):
# DPPO's MLP (a LayerNorm after each hidden Linear when present, then the activation) and
# ResidualMLP (Linear, pre-activation blocks x + L2(act(norm2(L1(act(norm1(x)))))), Linear).
def activation(name):
    erf = np.frompyfunc(math.erf, 1, 1)
    softplus = lambda x: np.where(x > 20, x, np.log1p(np.exp(np.minimum(x, 20))))
    return {
        "Mish": lambda x: x * np.tanh(softplus(x)),
        "ReLU": lambda x: np.maximum(x, 0),
        "ELU": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0))),
        "GELU": lambda x: 0.5 * x * (1 + erf(x / math.sqrt(2)).astype(np.float64)),
        "Tanh": np.tanh,
        "Softplus": softplus,
    }[name]


class Net:
    def __init__(self, a, s, names, name):
        self.a, self.s, self.name = a, s, name
        self.act = activation(names[name + ".activation"])
        self.n_layers, self.n_norms = int(s[name + ".n_layers"]), int(s[name + ".n_norms"])
        self.residual = bool(s[name + ".residual"])

    def lin(self, i, x):
        b = self.a[f"{self.name}.layers.{i}.bias"]
        w = self.a[f"{self.name}.layers.{i}.weight"].reshape(b.size, int(self.s[f"{self.name}.layers.{i}.in"]))
        return x @ w.T + b

    def norm(self, j, x):
        w, b = self.a[f"{self.name}.norms.{j}.weight"], self.a[f"{self.name}.norms.{j}.bias"]
        mu = x.mean(axis=1, keepdims=True)
        var = ((x - mu) ** 2).mean(axis=1, keepdims=True)
        return (x - mu) / np.sqrt(var + self.s[f"{self.name}.norms.{j}.eps"]) * w + b

    def __call__(self, x):
        ln = self.n_norms > 0
        if not self.residual:
            for i in range(self.n_layers - 1):
                x = self.lin(i, x)
                x = self.act(self.norm(i, x) if ln else x)
            return self.lin(self.n_layers - 1, x)[:, 0]
        h = self.lin(0, x)
        for blk in range((self.n_layers - 2) // 2):
            y = self.norm(2 * blk, h) if ln else h
            y = self.lin(1 + 2 * blk, self.act(y))
            y = self.norm(2 * blk + 1, y) if ln else y
            h = h + self.lin(2 + 2 * blk, self.act(y))
        return self.lin(self.n_layers - 1, h)[:, 0]


def time_embedding(k, dim):
    half = dim // 2
    f = np.exp(-(math.log(10000.0) / (half - 1)) * np.arange(half))
    return np.concatenate([np.sin(k[:, None] * f), np.cos(k[:, None] * f)], axis=1)


def inner_value(a, s, names, obs, x, k):
    d = int(s["vk.time_dim"])
    mish = activation("Mish")
    t = time_embedding(k.astype(np.float64), d)
    t = mish(t @ a["vk.time_fc1.weight"].reshape(2 * d, d).T + a["vk.time_fc1.bias"])
    t = t @ a["vk.time_fc2.weight"].reshape(d, 2 * d).T + a["vk.time_fc2.bias"]
    return Net(a, s, names, "vk")(np.concatenate([obs, x, t], axis=1))


def ensemble(a, s, names, prefix, obs, act):
    heads = [Net(a, s, names, f"{prefix}_{h}")(np.concatenate([obs, act], axis=1)) for h in range(int(s["heads"]))]
    return np.min(heads, axis=0) if s["aggregation_min"] else np.mean(heads, axis=0)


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
    a, s, names = load(d)
    B, K, P, E = int(s["B"]), int(s["K"]), int(s["positions"]), int(s["epochs"])
    if P != K + 1:
        raise AssertionError(f"V_k positions {P}, expected K_ft + 1 = {K + 1}")
    O = a["obs"].size // B
    A = a["actions"].size // B
    obs, nobs, act = a["obs"].reshape(B, O), a["next_obs"].reshape(B, O), a["actions"].reshape(B, A)
    chains = a["chains"].reshape(B, K + 1, A)
    # The networks: Qtarget(s', a') of every epoch with the heads before the update, Qhat
    # (V_k's target) with the copied heads, V_k at every position with the fitted V_k.
    for e in range(E):
        close(f"q_next_{e} (networks)", a[f"q_next_{e}"],
              ensemble(a, s, names, "q_target_before", nobs, a[f"next_actions_{e}"].reshape(B, A)), 1e-3, 1e-3)
    close("qhat (networks)", a["qhat"], ensemble(a, s, names, "q_target_after", obs, act), 1e-3, 1e-3)
    xs = np.concatenate([chains[:, :K, :], act[:, None, :]], axis=1).reshape(B * P, A)
    ks = np.tile(np.arange(P), B)
    close("vk_values (networks)", a["vk_values"], inner_value(a, s, names, np.repeat(obs, P, axis=0), xs, ks),
          1e-3, 1e-3)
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
