"""dia.Trainer (bindings/python, over include/dia_train.h) on the numpy point-mass example
(examples/train_python/point_mass.py): a short DIA run completes with finite losses and
counted episodes, is bit-identical when repeated and when the base comes as a dia.Policy,
its snapshot acts, and refused calls raise DiaError with the C status and change nothing.

Run by ctest (train_abi.PythonTrainer) with PYTHONPATH=bindings/python, DIA_LIBRARY,
DIA_TRAIN_LIBRARY and DIA_MAKE_TOY_POLICY set."""

import math
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "examples", "train_python"))

import dia  # noqa: E402
import point_mass  # noqa: E402

TIMES = {"t_rollout", "t_advantage", "t_update", "t_critics", "t_eval", "t_total"}


def strip_times(rows):
    return [{k: v for k, v in r.items() if k not in TIMES} for r in rows]


def same(a, b):
    """Row dicts equal bit for bit (NaN == NaN)."""
    return len(a) == len(b) and all(
        ra.keys() == rb.keys() and all(
            (isinstance(ra[k], float) and math.isnan(ra[k]) and math.isnan(rb[k])) or ra[k] == rb[k]
            for k in ra) for ra, rb in zip(a, b))


class TrainerTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.base = os.path.join(cls.tmp.name, "base.dia")
        subprocess.run([os.environ["DIA_MAKE_TOY_POLICY"], cls.base, "--seed", "2"], check=True)
        cls.rows, cls.policy = point_mass.train(cls.base, iterations=2, n_envs=4, quiet=True)

    @classmethod
    def tearDownClass(cls):
        cls.policy.close()
        cls.tmp.cleanup()

    def test_run_completes(self):
        self.assertEqual([r["itr"] for r in self.rows], [0, 1])
        # 8 decisions x 4 steps: each env ends one episode (at most 30 steps) per iteration.
        for r in self.rows:
            self.assertGreaterEqual(r["train_episodes"], 4)
            self.assertTrue(math.isfinite(r["train_return"]))
            for k in ("pg_loss", "v_loss", "q_loss", "vk_loss", "adv_out_std"):
                self.assertTrue(math.isfinite(r[k]), k)
            self.assertTrue(math.isnan(r["eval_return"]))  # the ABI never evaluates
        self.assertLess(self.rows[0]["env_steps"], self.rows[1]["env_steps"])
        self.assertLessEqual(self.rows[1]["env_steps"], 2 * 4 * 8 * 4)

    def test_repeatable_and_policy_base(self):
        again, p = point_mass.train(self.base, iterations=2, n_envs=4, quiet=True)
        p.close()
        self.assertTrue(same(strip_times(self.rows), strip_times(again)))
        with dia.Policy.load(self.base) as base:
            from_policy, p = point_mass.train(base, iterations=2, n_envs=4, quiet=True)
        p.close()
        self.assertTrue(same(strip_times(self.rows), strip_times(from_policy)))

    def test_run_dir_and_resume(self):
        run_dir = os.path.join(self.tmp.name, "run")
        env = point_mass.PointMass(4, seed=0)  # the caller's env outlives the trainer
        t = dia.Trainer(point_mass.CONFIG % {"iterations": 2, "actor_lr": 3e-3}, self.base, 4, run_dir=run_dir)
        first = point_mass.iteration(t, env)
        t.close()
        self.assertTrue(os.path.exists(os.path.join(run_dir, "checkpoint", "policy_1.dia")))
        t = dia.Trainer.resume(run_dir)
        self.assertEqual((t.info.iteration, t.info.expects), (1, "act"))
        second = point_mass.iteration(t, env)
        self.assertEqual(t.info.expects, "done")
        t.save(os.path.join(self.tmp.name, "final.dia"))
        t.close()
        self.assertTrue(same(strip_times(self.rows), strip_times([first, second])))
        with open(os.path.join(run_dir, "metrics.csv")) as f:
            self.assertEqual(len(f.read().splitlines()), 3)
        with dia.Policy.load(os.path.join(self.tmp.name, "final.dia")) as p:
            self.assertEqual(p.info.ft_denoising_steps, 5)

    def test_snapshot_acts(self):
        self.assertEqual(self.policy.info.act_steps, 4)
        self.assertTrue(math.isfinite(point_mass.evaluate(self.policy, episodes=2)))

    def test_refused_calls(self):
        t = dia.Trainer(point_mass.CONFIG % {"iterations": 1, "actor_lr": 3e-3}, self.base, 2)
        obs = np.zeros((2, 4), dtype=np.float32)
        bad = obs.copy()
        bad[1, 2] = np.nan
        with self.assertRaises(dia.DiaError) as e:
            t.act(bad)
        self.assertEqual(e.exception.status, dia.Status.NON_FINITE)
        self.assertIn("env 1", e.exception.message)
        with self.assertRaises(dia.DiaError) as e:
            t.act(np.zeros(7))
        self.assertEqual(e.exception.status, dia.Status.SIZE_MISMATCH)
        with self.assertRaises(dia.DiaError) as e:
            t.observe(np.zeros(2), [0, 0], [0, 0], obs)
        self.assertEqual(e.exception.status, dia.Status.CALL_ORDER)
        with self.assertRaises(dia.DiaError) as e:
            t.update()
        self.assertEqual(e.exception.status, dia.Status.CALL_ORDER)
        self.assertEqual(t.info.expects, "act")
        t.act(obs)
        self.assertEqual(t.info.expects, "observe")
        with self.assertRaises(dia.DiaError) as e:
            t.observe([0.0, float("inf")], [0, 0], [0, 0], obs)
        self.assertEqual(e.exception.status, dia.Status.NON_FINITE)
        t.observe([0.0, 0.0], [0, 0], [0, 0], obs)
        self.assertEqual(t.info.decision, 1)
        t.close()


if __name__ == "__main__":
    unittest.main()
