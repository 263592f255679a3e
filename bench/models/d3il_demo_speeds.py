#!/usr/bin/env python3
"""Action bounds and speeds of D3IL's human "avoiding" demonstrations, per DPPO subset.

Reads D3IL's per-episode pickles (data/avoiding/data/env_*.pkl of D3IL's repository) with
the standard library only: a restricted unpickler that rebuilds numpy arrays from their
raw bytes (no numpy needed, and no other global can be loaded). Builds steps as DPPO's
avoiding dataset does (obs[t] = desired (x, y), actual (x, y); action[t] = desired[t+1] -
desired[t], float32), applies DPPO's mode filter per variant (desired modes {5, 6}, {5, 7},
{5, 8}, required {1, 2}, read off the desired position: rows 1 and 2 within +-0.01 of the
row, row 3 wherever y >= 0.26) and prints what the DPPO normalisation of that subset is
(action min/max: a DPPO policy's per-step bound) and how fast the humans move.

    python3 bench/models/d3il_demo_speeds.py DIR_WITH_PICKLES

Used by models/README.md "Avoid: the return ceiling".
"""

import glob
import os
import pickle
import struct
import sys

LEVEL, OFFSET = 0.18, 0.075
ROW_Y = (-0.1, -0.1 + LEVEL, -0.1 + 2 * LEVEL)  # D3IL's float arithmetic
GOAL_Y = 0.4


class _Dtype:
    def __init__(self, name, *_):
        self.name = name

    def __setstate__(self, state):
        if state[1] not in ("<", "|", "="):
            raise pickle.UnpicklingError("big-endian array")


class _Array:
    def __setstate__(self, state):
        _, shape, dtype, fortran, raw = state
        if fortran:
            raise pickle.UnpicklingError("Fortran-order array")
        code = {"f8": "d", "f4": "f", "i8": "q", "i4": "i", "u1": "B", "b1": "?"}.get(dtype.name)
        if code is None:
            raise pickle.UnpicklingError("dtype " + dtype.name)
        n = 1
        for s in shape:
            n *= s
        values = struct.unpack("<%d%s" % (n, code), raw)
        self.shape = tuple(shape)
        width = shape[-1] if len(shape) == 2 else 1
        self.rows = [values[i * width:(i + 1) * width] for i in range(n // max(width, 1))]


def _reconstruct(_cls, _shape, _dtype):
    return _Array()


class _Unpickler(pickle.Unpickler):
    def find_class(self, module, name):
        if module.startswith("numpy") and name == "_reconstruct":
            return _reconstruct
        if module == "numpy" and name == "ndarray":
            return _Array
        if module == "numpy" and name == "dtype":
            return _Dtype
        if module.startswith("numpy") and name == "scalar":
            return lambda dtype, raw: raw
        raise pickle.UnpicklingError("refusing global %s.%s" % (module, name))


def f32(v):
    return struct.unpack("f", struct.pack("f", v))[0]


def dppo_modes(x, y):
    """The modes DPPO's filter reads off one desired position (filter_d3il_avoid_data.py)."""
    m = set()
    if y - 0.01 <= ROW_Y[0] <= y + 0.01:
        if x < 0.5:
            m.add(0)
        elif x > 0.5:
            m.add(1)
    if y - 0.01 <= ROW_Y[1] <= y + 0.01:
        if x < 0.5 - OFFSET:
            m.add(2)
        elif 0.5 - OFFSET < x < 0.5 + OFFSET:
            m.add(3)
        elif x > 0.5 + OFFSET:
            m.add(4)
    if y >= ROW_Y[2]:
        if x < 0.5 - 2 * OFFSET:
            m.add(5)
        if 0.5 - 2 * OFFSET < x < 0.5:
            m.add(6)
        elif 0.5 < x < 0.5 + 2 * OFFSET:
            m.add(7)
        elif x > 0.5 - 2 * OFFSET:
            m.add(8)
    return m


def load(directory):
    episodes = []
    for path in sorted(glob.glob(os.path.join(directory, "*.pkl"))):
        with open(path, "rb") as f:
            robot = _Unpickler(f).load()["robot"]
        des = [r[:2] for r in robot["des_c_pos"].rows]
        act = [r[:2] for r in robot["c_pos"].rows]
        obs = [(f32(d[0]), f32(d[1])) for d in des[:-1]]
        actions = [(f32(des[t + 1][0] - des[t][0]), f32(des[t + 1][1] - des[t][1]))
                   for t in range(len(des) - 1)]
        modes = set()
        for x, y in obs:
            modes |= dppo_modes(x, y)
        episodes.append({"name": os.path.basename(path), "obs": obs, "actions": actions,
                         "actual": act, "modes": modes})
    if not episodes:
        raise SystemExit("no *.pkl files in " + directory)
    return episodes


def report(name, eps):
    acts = [a for e in eps for a in e["actions"]]
    xs, ys = [a[0] for a in acts], [a[1] for a in acts]
    y_hi = max(ys)
    first_des = [next((t for t, o in enumerate(e["obs"]) if o[1] > GOAL_Y), -1) for e in eps]
    first_act = [next((t for t, a in enumerate(e["actual"]) if a[1] > GOAL_Y), -1) for e in eps]
    print("%s: %d episodes, %d steps" % (name, len(eps), len(acts)))
    print("  action x [%.6f, %.6f], y [%.6f, %.6f]" % (min(xs), max(xs), min(ys), max(ys)))
    print("  mean dy %.6f (%.0f%% of max), dy >= 0.98 max on %.0f%% of steps, mean |dx| %.6f"
          % (sum(ys) / len(ys), 100 * sum(ys) / len(ys) / y_hi,
             100 * sum(y >= 0.98 * y_hi for y in ys) / len(ys), sum(abs(x) for x in xs) / len(xs)))
    print("  first step with desired y > 0.4: %s; actual y > 0.4: %s"
          % (sorted(first_des), sorted(first_act)))
    # Steps with the desired y in each band (start..row 1..row 2..row 3..0.4) until it
    # first passes 0.4, mean over the episodes that get there.
    bands, n = [0.0] * 4, 0
    for e in eps:
        if not any(o[1] > GOAL_Y for o in e["obs"]):
            continue
        n += 1
        for _, y in e["obs"]:
            if y > GOAL_Y:
                break
            bands[sum(y > r for r in ROW_Y)] += 1
    print("  steps per desired-y band (start..row 1..row 2..row 3..0.4), mean of %d: %s"
          % (n, "/".join("%.1f" % (b / max(n, 1)) for b in bands)))


def main():
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    eps = load(sys.argv[1])
    report("all", eps)
    for variant, desired in (("m1", {5, 6}), ("m2", {5, 7}), ("m3", {5, 8})):
        report(variant, [e for e in eps if e["modes"] & desired and {1, 2} <= e["modes"]])


if __name__ == "__main__":
    main()
