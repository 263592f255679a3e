#!/usr/bin/env python3
"""Test helper: turns SRC/<name>.txt (rows "des_x des_y des_z c_x c_y c_z") into
DST/<name>.pkl in D3IL's per-episode format: {"robot": {"des_c_pos": T x 3 float64,
"c_pos": T x 3 float64}, "context": ...}. A file named bad_missing_c_pos.txt produces a
pickle without robot.c_pos; bad_not_pickle.txt is copied as is.
Usage: make_pickles.py SRC DST"""
import os
import pickle
import shutil
import sys

import numpy as np

src, dst = sys.argv[1], sys.argv[2]
os.makedirs(dst, exist_ok=True)
for n in sorted(os.listdir(src)):
    stem = n[:-4]
    if n == "bad_not_pickle.txt":
        shutil.copy(os.path.join(src, n), os.path.join(dst, stem + ".pkl"))
        continue
    a = np.loadtxt(os.path.join(src, n), dtype=np.float64, ndmin=2)
    robot = {"des_c_pos": a[:, 0:3], "c_pos": a[:, 3:6], "gripper_width": np.zeros(len(a))}
    if stem == "bad_missing_c_pos":
        del robot["c_pos"]
    with open(os.path.join(dst, stem + ".pkl"), "wb") as f:
        pickle.dump({"robot": robot, "context": np.zeros(2)}, f)
