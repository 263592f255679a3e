#!/usr/bin/env python3
"""Reads D3IL "avoiding" demonstrations for `dia import-d3il` (docs/DATASETS.md).

D3IL stores one pickle per episode: a dict whose "robot" entry holds "des_c_pos" (the
desired Cartesian position the teleoperator commanded) and "c_pos" (the measured one),
each a T x 3 array. As DPPO's avoiding dataset builds them, step t of an episode has
    obs[t]    = (des_c_pos[t, :2], c_pos[t, :2])          t = 0 .. T-2, float32
    action[t] = des_c_pos[t+1, :2] - des_c_pos[t, :2]      (difference in the file's
                                                           precision, then float32)
so an episode of T records gives T-1 steps. With --variant, DPPO's mode filter for the
variant is applied (see mode_flags); without it every episode is kept.

Output (to --out, or stdout): a line-oriented text file the C++ side parses and writes as
HDF5, so this tool needs nothing beyond Python's standard library and numpy (the pickles
hold numpy arrays):
    dia-d3il 1
    kept <files kept> of <files read>
    dropped <file name> <reason, rest of line>          (zero or more)
    episode <file name> <steps>
    <obs x 4> <action x 2>                              (one line per step, %.9g: the
                                                        float32 values round-trip exactly)
    end
Errors (unreadable file, missing keys, bad shapes, non-finite values, nothing kept) go to
stderr with the file's name, exit status 1, and nothing is written to --out.
"""

import argparse
import os
import pickle
import sys

import numpy as np

# DPPO's variants (d56_r12, d57_r12, d58_r12): an episode is kept when its desired
# position shows one of the desired modes at some step and every required mode at some
# step, and never an avoided mode.
VARIANTS = {
    "m1": {"desired": (5, 6), "required": (1, 2), "avoid": ()},
    "m2": {"desired": (5, 7), "required": (1, 2), "avoid": ()},
    "m3": {"desired": (5, 8), "required": (1, 2), "avoid": ()},
}

# The geometry as D3IL's avoiding env derives it (the same float arithmetic, so the row 2
# height is 0.07999999999999999, not 0.08).
LEVEL_DISTANCE = 0.18
OBSTACLE_OFFSET = 0.075
L1_Y = -0.1
L2_Y = -0.1 + LEVEL_DISTANCE
L3_Y = -0.1 + 2 * LEVEL_DISTANCE
L1_X = 0.5
L2_LEFT_X, L2_RIGHT_X = 0.5 - OBSTACLE_OFFSET, 0.5 + OBSTACLE_OFFSET
L3_LEFT_X, L3_MID_X, L3_RIGHT_X = 0.5 - 2 * OBSTACLE_OFFSET, 0.5, 0.5 + 2 * OBSTACLE_OFFSET


def mode_flags(x, y):
    """The modes DPPO's filter reads off one desired position (a set of mode numbers).

    Rows 1 and 2 within +-0.01 of the row's height; row 3 wherever y >= its height (not
    latched: every such step counts). Strict inequalities, so a point exactly on a
    boundary flags no mode of that row, except that row 3's last case is "x > 0.35",
    which DPPO tests after the (0.35, 0.5) and (0.5, 0.65) cases: x = 0.5 exactly and
    x >= 0.65 both flag mode 8.
    """
    modes = set()
    if y - 0.01 <= L1_Y <= y + 0.01:
        if x < L1_X:
            modes.add(0)
        elif x > L1_X:
            modes.add(1)
    if y - 0.01 <= L2_Y <= y + 0.01:
        if x < L2_LEFT_X:
            modes.add(2)
        elif L2_LEFT_X < x < L2_RIGHT_X:
            modes.add(3)
        elif x > L2_RIGHT_X:
            modes.add(4)
    if y >= L3_Y:
        if x < L3_LEFT_X:
            modes.add(5)
        if L3_LEFT_X < x < L3_MID_X:
            modes.add(6)
        elif L3_MID_X < x < L3_RIGHT_X:
            modes.add(7)
        elif x > L3_LEFT_X:
            modes.add(8)
    return modes


def keep_reason(obs, variant):
    """None if the episode passes the variant's filter, else why not."""
    v = VARIANTS[variant]
    desired = False
    required = {m: False for m in v["required"]}
    for row in obs:
        # float32 values, compared in double precision (as numpy promotes them).
        modes = mode_flags(float(row[0]), float(row[1]))
        if modes & set(v["avoid"]):
            return "passes an avoided mode"
        if modes & set(v["desired"]):
            desired = True
        for m in required:
            if m in modes:
                required[m] = True
    if not desired:
        return "no desired mode %s" % "/".join(str(m) for m in v["desired"])
    missing = [str(m) for m, seen in required.items() if not seen]
    if missing:
        return "misses required mode %s" % "/".join(missing)
    return None


class ImportError_(Exception):
    pass


def load_episode(path):
    name = os.path.basename(path)
    try:
        with open(path, "rb") as f:
            state = pickle.load(f)
    except Exception as e:  # any unpickling failure is the file's fault
        raise ImportError_("%s: not a readable pickle (%s)" % (name, e))
    if not isinstance(state, dict) or not isinstance(state.get("robot"), dict):
        raise ImportError_("%s: expected a dict with a 'robot' dict" % name)
    arrays = {}
    for key in ("des_c_pos", "c_pos"):
        if key not in state["robot"]:
            raise ImportError_("%s: robot.%s missing" % (name, key))
        a = np.asarray(state["robot"][key])
        if a.ndim != 2 or a.shape[1] < 2 or not np.issubdtype(a.dtype, np.number):
            raise ImportError_("%s: robot.%s must be a numeric T x 3 array, got shape %s"
                               % (name, key, a.shape))
        if not np.all(np.isfinite(a[:, :2])):
            raise ImportError_("%s: robot.%s holds a non-finite value" % (name, key))
        arrays[key] = a
    des, cur = arrays["des_c_pos"][:, :2], arrays["c_pos"][:, :2]
    if des.shape[0] != cur.shape[0]:
        raise ImportError_("%s: robot.des_c_pos has %d rows, robot.c_pos %d"
                           % (name, des.shape[0], cur.shape[0]))
    if des.shape[0] < 2:
        raise ImportError_("%s: %d records, at least 2 needed for one step" % (name, des.shape[0]))
    obs = np.concatenate((des, cur), axis=-1)[:-1].astype(np.float32)
    actions = (des[1:] - des[:-1]).astype(np.float32)
    if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(actions))):
        raise ImportError_("%s: a value overflows float32" % name)
    return obs, actions


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("dir", help="directory of D3IL per-episode pickle files")
    p.add_argument("--variant", choices=sorted(VARIANTS), help="apply DPPO's mode filter")
    p.add_argument("--out", help="output text file (default stdout)")
    a = p.parse_args(argv)
    if not os.path.isdir(a.dir):
        print("import_d3il: %s: not a directory" % a.dir, file=sys.stderr)
        return 1
    # Sorted by name so the output does not depend on the file system's order.
    names = sorted(n for n in os.listdir(a.dir) if os.path.isfile(os.path.join(a.dir, n)))
    if not names:
        print("import_d3il: %s: no files" % a.dir, file=sys.stderr)
        return 1
    kept, dropped = [], []
    try:
        for n in names:
            obs, actions = load_episode(os.path.join(a.dir, n))
            reason = keep_reason(obs, a.variant) if a.variant else None
            if reason is None:
                kept.append((n, obs, actions))
            else:
                dropped.append((n, reason))
    except ImportError_ as e:
        print("import_d3il: %s" % e, file=sys.stderr)
        return 1
    if not kept:
        print("import_d3il: no episode of %s passes the %s filter" % (a.dir, a.variant), file=sys.stderr)
        return 1
    lines = ["dia-d3il 1", "kept %d of %d" % (len(kept), len(names))]
    lines += ["dropped %s %s" % (n, r) for n, r in dropped]
    for n, obs, actions in kept:
        if any(c.isspace() for c in n):
            print("import_d3il: %s: file names with spaces are not supported" % n, file=sys.stderr)
            return 1
        lines.append("episode %s %d" % (n, obs.shape[0]))
        for o, u in zip(obs, actions):
            lines.append(" ".join("%.9g" % float(v) for v in (*o, *u)))
    lines.append("end")
    text = "\n".join(lines) + "\n"
    if a.out:
        tmp = a.out + ".tmp.%d" % os.getpid()
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, a.out)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
