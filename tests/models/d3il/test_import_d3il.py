"""DPPO's avoid mode filter as scripts/import_d3il.py applies it: the mode each desired
position flags (windows, strict inequalities, DPPO's row-3 quirks) and the keep rule."""
import os
import sys
import unittest

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "..", "scripts"))
import import_d3il as imp  # noqa: E402


class ModeFlags(unittest.TestCase):
    def test_rows_1_and_2_use_a_window_of_001(self):
        self.assertEqual(imp.mode_flags(0.6, -0.1), {1})
        self.assertEqual(imp.mode_flags(0.4, -0.095), {0})
        self.assertEqual(imp.mode_flags(0.4, -0.115), set())   # outside +-0.01
        self.assertEqual(imp.mode_flags(0.5, -0.1), set())     # on the boundary: none
        self.assertEqual(imp.mode_flags(0.3, 0.08), {2})
        self.assertEqual(imp.mode_flags(0.5, 0.085), {3})
        self.assertEqual(imp.mode_flags(0.6, 0.075), {4})
        self.assertEqual(imp.mode_flags(0.425, 0.08), set())
        self.assertEqual(imp.mode_flags(0.3, 0.095), set())

    def test_row_3_counts_every_step_above_026(self):
        self.assertEqual(imp.mode_flags(0.3, 0.26), {5})
        self.assertEqual(imp.mode_flags(0.3, 0.259), set())
        self.assertEqual(imp.mode_flags(0.4, 0.45), {6})
        self.assertEqual(imp.mode_flags(0.6, 0.3), {7})
        self.assertEqual(imp.mode_flags(0.7, 0.3), {8})
        # DPPO's last case is "x > 0.35": x = 0.5 and x = 0.65 exactly flag mode 8,
        # x = 0.35 exactly flags nothing.
        self.assertEqual(imp.mode_flags(0.5, 0.3), {8})
        self.assertEqual(imp.mode_flags(0.65, 0.3), {8})
        self.assertEqual(imp.mode_flags(0.35, 0.3), set())


def path(xs):
    """Desired positions climbing in y by 0.01 through the x of each row (rows at -0.1,
    0.08, 0.26 and beyond), as float32 obs rows (des x, des y, c x, c y)."""
    ys = np.arange(-0.28, 0.45, 0.01)
    knots_y = [-0.28, -0.1, 0.08, 0.26, 0.45]
    x = np.interp(ys, knots_y, [0.525] + list(xs) + [xs[-1]])
    return np.stack([x, ys, x, ys], axis=1).astype(np.float32)


class KeepRule(unittest.TestCase):
    def test_variants(self):
        p125, p126, p127, p128 = (path([0.6, 0.3, x]) for x in (0.3, 0.42, 0.58, 0.72))
        self.assertIsNone(imp.keep_reason(p125, "m1"))
        self.assertIsNone(imp.keep_reason(p126, "m1"))
        self.assertIn("no desired mode", imp.keep_reason(p127, "m1"))
        self.assertIsNone(imp.keep_reason(p127, "m2"))
        self.assertIsNone(imp.keep_reason(p128, "m3"))
        self.assertIn("no desired mode", imp.keep_reason(p128, "m2"))
        p025 = path([0.4, 0.3, 0.3])
        self.assertIn("misses required mode 1", imp.keep_reason(p025, "m1"))
        p135 = path([0.6, 0.5, 0.3])
        self.assertIn("misses required mode 2", imp.keep_reason(p135, "m1"))

    def test_any_step_counts_not_only_the_first(self):
        # Through mode 7 at y = 0.26, then over to mode 6's x: kept for M1 (DPPO does not
        # latch row 3, and M1 avoids no mode).
        p = path([0.6, 0.3, 0.58])
        p[-5:, 0] = 0.42
        self.assertIsNone(imp.keep_reason(p, "m1"))


if __name__ == "__main__":
    unittest.main()
