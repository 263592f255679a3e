"""Tests of the ctypes binding (bindings/python/dia) against libdia.so, run from ctest with
the system python3 and Debian's numpy (tests/runtime/checkpoint.cmake sets DIA_LIBRARY,
PYTHONPATH, DIA_ACT_DUMP and DIA_MAKE_CHECKPOINT).

The C++ == Python determinism check compares bit for bit with act_dump, a C++ program
that drives include/dia.h directly."""

import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import unittest
import zlib

import numpy as np

import dia

ACT_DUMP = os.environ.get("DIA_ACT_DUMP")
MAKE_CHECKPOINT = os.environ.get("DIA_MAKE_CHECKPOINT")

# The "tiny" preset of runtime/checkpoint/random_model.cpp.
TINY = dict(obs_dim=3, action_dim=2, horizon_steps=2, act_steps=2, cond_steps=1,
            denoising_steps=5, ft_denoising_steps=3)


def obs_of_call(call, size):
    """act_dump's observation: ((7 i + 3 c) mod 11 - 5) * 0.25, exact in float32."""
    i = np.arange(size)
    return ((((7 * i + 3 * call) % 11) - 5) * 0.25).astype(np.float32)


def run_act_dump(path, seed, calls, exploring=False, chain=False):
    args = [ACT_DUMP, path, str(seed), str(calls)]
    if exploring:
        args.append("--exploring")
    if chain:
        args.append("--chain")
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    rows = {"actions": [], "chain": []}
    for line in out.splitlines():
        tag, *vals = line.split()
        rows[tag].append(np.array([float.fromhex(v) for v in vals], dtype=np.float32))
    return rows


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float32).view(np.uint32)


class PythonBinding(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        if not (ACT_DUMP and MAKE_CHECKPOINT):
            raise unittest.SkipTest("DIA_ACT_DUMP / DIA_MAKE_CHECKPOINT not set (run via ctest)")
        cls.tmp = tempfile.mkdtemp(prefix="dia_py_")
        cls.tiny = os.path.join(cls.tmp, "tiny.dia")
        subprocess.run([MAKE_CHECKPOINT, cls.tiny, "--preset", "tiny", "--seed", "3",
                        "--obs-range", "-2", "2", "--action-range", "-0.5", "1.5"], check=True)
        cls.clipped = os.path.join(cls.tmp, "tiny_clip.dia")
        subprocess.run([MAKE_CHECKPOINT, cls.clipped, "--preset", "tiny", "--seed", "4",
                        "--critics", "--final-clip", "0.5"], check=True)
        cls.policy = dia.Policy.load(cls.tiny)

    @classmethod
    def tearDownClass(cls):
        cls.policy.close()
        shutil.rmtree(cls.tmp, ignore_errors=True)

    # ---- info and shapes ---------------------------------------------------------------

    def test_info_fields(self):
        info = self.policy.info
        for k, v in TINY.items():
            self.assertEqual(getattr(info, k), v, k)
        self.assertEqual(info.schema_version, 1)
        self.assertEqual(info.task_name, "tiny")
        self.assertTrue(info.creator.startswith("dia "), info.creator)
        self.assertEqual(info.obs_size, 3)
        self.assertEqual(info.chain_shape, (4, 2, 2))
        self.assertRegex(dia.version(), r"^\d+\.\d+\.\d+$")
        self.assertTrue(os.path.samefile(dia.library_path(), os.environ["DIA_LIBRARY"]))

    def test_act_shapes_and_ranges(self):
        with dia.Session(self.policy, seed=1, max_batch=4) as s:
            a = s.act(np.zeros(3))
            self.assertEqual(a.shape, (2, 2))
            self.assertEqual(a.dtype, np.float32)
            self.assertTrue(np.all(np.isfinite(a)))
            # Deterministic sampling ends on mu(x0) with x0 clipped to +-1 (denoised_clip_value)
            # and mu_from_x0[0] = 1 up to float rounding, so raw actions lie in the checkpoint's
            # action range [-0.5, 1.5] up to that rounding.
            self.assertTrue(np.all(a >= -0.5 - 1e-3) and np.all(a <= 1.5 + 1e-3), a)
            a2, chain = s.act_chain(np.ones((1, 3)))  # any shape of the right size
            self.assertEqual(a2.shape, (2, 2))
            self.assertEqual(chain.shape, (4, 2, 2))
            b = s.act_batch(np.zeros((3, 3)))
            self.assertEqual(b.shape, (3, 2, 2))
            b2, c2 = s.act_batch(np.zeros((4, 3)), return_chain=True)
            self.assertEqual(b2.shape, (4, 2, 2))
            self.assertEqual(c2.shape, (4, 4, 2, 2))

    def test_final_clip_checkpoint(self):
        with dia.Policy.load(self.clipped) as p, dia.Session(p, seed=9, deterministic=False) as s:
            for call in range(20):
                a, chain = s.act_chain(obs_of_call(call, 3))
                # Raw range [-1, 1]: raw == normalised; final_action_clip_value 0.5.
                self.assertLessEqual(float(np.max(np.abs(a))), 0.5 + 1e-6)
                # The chain's last entry is the action before the final clip.
                np.testing.assert_allclose(np.clip(chain[-1], -0.5, 0.5), a, rtol=0, atol=1e-6)

    # ---- errors ------------------------------------------------------------------------

    def assertDiaError(self, status, fn, *args, **kw):
        with self.assertRaises(dia.DiaError) as cm:
            fn(*args, **kw)
        self.assertEqual(cm.exception.status, status, str(cm.exception))
        self.assertTrue(cm.exception.message, "the library must explain the failure")
        return cm.exception

    def test_bad_observations_raise(self):
        with dia.Session(self.policy, max_batch=2) as s:
            self.assertDiaError(dia.Status.SIZE_MISMATCH, s.act, np.zeros(4))
            self.assertDiaError(dia.Status.SIZE_MISMATCH, s.act, np.zeros(2))
            self.assertDiaError(dia.Status.NON_FINITE, s.act, np.array([0.0, np.nan, 0.0]))
            self.assertDiaError(dia.Status.NON_FINITE, s.act_chain, np.array([np.inf, 0.0, 0.0]))
            self.assertDiaError(dia.Status.NON_FINITE, s.act_batch,
                                np.array([[0.0, 0.0, 0.0], [0.0, -np.inf, 0.0]]))
            # n > max_batch
            self.assertRaises(dia.DiaError, s.act_batch, np.zeros((3, 3)))
            # A rejected call leaves the stream unchanged: the next act equals a fresh session's.
            a = s.act(np.zeros(3))
        with dia.Session(self.policy, max_batch=2) as fresh:
            np.testing.assert_array_equal(bits(a), bits(fresh.act(np.zeros(3))))

    def test_bad_checkpoints_raise(self):
        self.assertDiaError(dia.Status.IO, dia.Policy.load, os.path.join(self.tmp, "absent.dia"))
        self.assertDiaError(dia.Status.BAD_CHECKPOINT, dia.Policy.from_bytes, b"")
        self.assertDiaError(dia.Status.BAD_CHECKPOINT, dia.Policy.from_bytes, b"not a checkpoint" * 8)
        data = open(self.tiny, "rb").read()
        e = self.assertDiaError(dia.Status.BAD_CHECKPOINT, dia.Policy.from_bytes, data[: len(data) // 2])
        flipped = bytearray(data)
        flipped[len(data) // 3] ^= 0x10
        self.assertDiaError(dia.Status.BAD_CHECKPOINT, dia.Policy.from_bytes, bytes(flipped))
        del e

    # ---- determinism -------------------------------------------------------------------

    def test_matches_cpp_bit_for_bit(self):
        for exploring in (False, True):
            ref = run_act_dump(self.tiny, 1234, 25, exploring=exploring, chain=True)
            with dia.Session(self.policy, seed=1234, deterministic=not exploring) as s:
                for call in range(25):
                    a, chain = s.act_chain(obs_of_call(call, 3))
                    np.testing.assert_array_equal(bits(a.reshape(-1)), bits(ref["actions"][call]),
                                                  f"exploring={exploring} call {call}")
                    np.testing.assert_array_equal(bits(chain.reshape(-1)), bits(ref["chain"][call]))
        # Plain act consumes the same noise as act_chain.
        ref = run_act_dump(self.tiny, 77, 10, exploring=True)
        with dia.Session(self.policy, seed=77, deterministic=False) as s:
            for call in range(10):
                np.testing.assert_array_equal(bits(s.act(obs_of_call(call, 3)).reshape(-1)),
                                              bits(ref["actions"][call]))

    def test_anytime_act_matches_cpp_bit_for_bit(self):
        # K = 5 (tiny): budgets 1, 2 and 5 steps per act_step call, chain on odd calls.
        ref = run_act_dump(self.tiny, 1234, 6, exploring=True, chain=True)
        for budget in (1, 2, 5):
            with dia.Session(self.policy, seed=1234, deterministic=False) as s:
                for call in range(6):
                    s.act_begin(obs_of_call(call, 3))
                    steps = 0
                    while not s.act_step(budget):
                        steps += 1
                    self.assertEqual(steps + 1, -(-5 // budget))
                    if call % 2:
                        a, chain = s.act_end(return_chain=True)
                        np.testing.assert_array_equal(bits(chain.reshape(-1)), bits(ref["chain"][call]))
                    else:
                        a = s.act_end()
                    np.testing.assert_array_equal(bits(a.reshape(-1)), bits(ref["actions"][call]),
                                                  f"budget {budget} call {call}")
        with dia.Session(self.policy) as s:
            e = self.assertDiaError(dia.Status.CALL_ORDER, s.act_step, 1)
            s.act_begin(np.zeros(3))
            self.assertDiaError(dia.Status.CALL_ORDER, s.act_end)
            self.assertDiaError(dia.Status.CALL_ORDER, s.act, np.zeros(3))
            self.assertRaises(ValueError, s.act_step, -1)
            s.act_cancel()
            self.assertEqual(s.act(np.zeros(3)).shape, (2, 2))
            del e

    def test_batch_equals_consecutive_calls(self):
        obs = np.stack([obs_of_call(c, 3) for c in range(5)])
        ref = run_act_dump(self.tiny, 5, 5, exploring=True)
        with dia.Session(self.policy, seed=5, deterministic=False, max_batch=5) as s:
            acts = s.act_batch(obs)
        for i in range(5):
            np.testing.assert_array_equal(bits(acts[i].reshape(-1)), bits(ref["actions"][i]))

    def test_batch_split_over_threads_is_bit_identical(self):
        """issue 13 item 2: threads=2 and 3 give the bits of threads=1, call after call."""
        obs = np.stack([obs_of_call(c, 3) for c in range(5)])
        outs = {}
        for threads in (1, 2, 3):
            with dia.Session(self.policy, seed=5, deterministic=False, max_batch=5,
                             threads=threads) as s:
                self.assertEqual(s.threads, threads)
                outs[threads] = [s.act_batch(obs[:n]) for n in (5, 1, 2, 3)]
        for threads in (2, 3):
            for a, b in zip(outs[threads], outs[1]):
                np.testing.assert_array_equal(bits(a.reshape(-1)), bits(b.reshape(-1)))
        with self.assertRaises(dia.DiaError) as e:
            dia.Session(self.policy, max_batch=2, threads=100000)
        self.assertEqual(e.exception.status, dia.Status.INVALID_ARGUMENT)
        for bad in (0, -1, 2**31, 1.5):
            with self.assertRaises((ValueError, TypeError), msg=str(bad)):
                dia.Session(self.policy, threads=bad)

    def test_bf16_weights_session(self):
        """issue 13 item 3: weights="bf16" is deterministic and close to float32, "fp32" on a
        float32 file is the default session, and a bad format is refused before the C call."""
        obs = np.stack([obs_of_call(c, 3) for c in range(4)])
        runs = {}
        for w in ("checkpoint", "fp32", "bf16", "bf16"):
            with dia.Session(self.policy, seed=3, max_batch=4, weights=w) as s:
                self.assertEqual(s.weights, w)
                runs.setdefault(w, []).append(s.act_batch(obs))
        np.testing.assert_array_equal(bits(runs["fp32"][0].reshape(-1)), bits(runs["checkpoint"][0].reshape(-1)))
        np.testing.assert_array_equal(bits(runs["bf16"][0].reshape(-1)), bits(runs["bf16"][1].reshape(-1)))
        self.assertFalse(np.array_equal(runs["bf16"][0], runs["fp32"][0]))
        np.testing.assert_allclose(runs["bf16"][0], runs["fp32"][0], atol=0.1)
        for bad in ("fp16", "", 2):
            with self.assertRaises(ValueError, msg=repr(bad)):
                dia.Session(self.policy, weights=bad)

    def test_reseed_and_sessions_agree(self):
        obs = obs_of_call(0, 3)
        with dia.Session(self.policy, seed=8, deterministic=False) as s1, \
                dia.Session(self.policy, seed=8, deterministic=False) as s2, \
                dia.Session(self.policy, seed=9, deterministic=False) as s3:
            a1 = [s1.act(obs) for _ in range(3)]
            a2 = [s2.act(obs) for _ in range(3)]
            a3 = s3.act(obs)
            for x, y in zip(a1, a2):
                np.testing.assert_array_equal(bits(x), bits(y))
            self.assertFalse(np.array_equal(a1[0], a3), "another seed must give other noise")
            self.assertFalse(np.array_equal(a1[0], a1[1]), "the stream must advance")
            s1.reseed(8)
            np.testing.assert_array_equal(bits(s1.act(obs)), bits(a1[0]))

    def test_from_bytes_equals_load(self):
        data = open(self.tiny, "rb").read()
        with dia.Policy.from_bytes(data) as p:
            self.assertEqual(p.info, self.policy.info)
            with dia.Session(p, seed=3) as s1, dia.Session(self.policy, seed=3) as s2:
                for c in range(4):
                    o = obs_of_call(c, 3)
                    np.testing.assert_array_equal(bits(s1.act(o)), bits(s2.act(o)))

    def test_session_keeps_its_policy_alive(self):
        p = dia.Policy.load(self.tiny)
        s = dia.Session(p, seed=2)
        del p  # the session holds the policy: acting must still work
        self.assertEqual(s.act(np.zeros(3)).shape, (2, 2))
        s.close()
        self.assertRaises(ValueError, s.act, np.zeros(3))

    # ---- lifetime and argument ranges (issue 12) ---------------------------------------

    def run_isolated(self, body):
        """Runs `body` (Python source using dia, np and the path TINY_PATH) in a fresh
        interpreter, so a segfault fails this test instead of killing the suite."""
        code = "import numpy as np, dia\nTINY_PATH = %r\n" % self.tiny + body
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=60)
        self.assertEqual(r.returncode, 0, "rc %d\nstdout: %s\nstderr: %s"
                         % (r.returncode, r.stdout, r.stderr))
        return r.stdout

    def test_session_outlives_closed_policy(self):
        """issue 12 #1: a Session made inside `with Policy.load(...)` acts after the block
        (the C policy's free is deferred until the last session closes)."""
        out = self.run_isolated(
            "with dia.Policy.load(TINY_PATH) as p:\n"
            "    s = dia.Session(p, seed=2)\n"
            "    ref = dia.Session(p, seed=2)\n"
            "    want = ref.act(np.zeros(3)); ref.close()\n"
            "got = s.act(np.zeros(3))\n"
            "assert (got == want).all(), (got, want)\n"
            "try:\n"
            "    dia.Session(p)\n"
            "    raise SystemExit('Session on a closed policy did not raise')\n"
            "except ValueError as e:\n"
            "    print('refused:', e)\n"
            "s.close()\n"
            "p.close()\n"  # idempotent
            "print('ok')\n")
        self.assertIn("refused:", out)
        self.assertIn("ok", out)

    def test_policy_close_then_many_sessions_close(self):
        self.run_isolated(
            "p = dia.Policy.load(TINY_PATH)\n"
            "ss = [dia.Session(p, seed=i) for i in range(3)]\n"
            "p.close(); del p\n"
            "for s in ss:\n"
            "    assert s.act(np.zeros(3)).shape == (2, 2)\n"
            "    s.close()\n"
            "    s.close()\n")

    def test_out_of_range_ints_rejected(self):
        """issue 12 #5: ctypes would truncate 2**32+4 to 4; the binding refuses it."""
        for kw in (dict(max_batch=2**32 + 4), dict(max_batch=2**31), dict(max_batch=0),
                   dict(max_batch=-1), dict(seed=2**64), dict(seed=-1), dict(max_batch=2.5)):
            with self.assertRaises((ValueError, TypeError), msg=str(kw)):
                dia.Session(self.policy, **kw)
        with dia.Session(self.policy, seed=2**64 - 1, max_batch=2) as s:
            self.assertRaises(ValueError, s.reseed, 2**64)
            self.assertRaises(ValueError, s.reseed, -5)
            s.reseed(2**64 - 1)

    # ---- the file format, with only the standard library -------------------------------

    def test_file_layout_and_checksum(self):
        """docs/CHECKPOINT.md: identifier at bytes 4..7, CRC-32 of the file with the checksum
        field zeroed, read here without any FlatBuffers code."""
        b = bytearray(open(self.tiny, "rb").read())
        self.assertEqual(bytes(b[4:8]), b"DIA1")
        root = struct.unpack_from("<I", b, 0)[0]
        vtable = root - struct.unpack_from("<i", b, root)[0]
        vt_size = struct.unpack_from("<H", b, vtable)[0]

        def field_offset(index):
            slot = 4 + 2 * index
            return struct.unpack_from("<H", b, vtable + slot)[0] if slot < vt_size else 0

        self.assertEqual(struct.unpack_from("<I", b, root + field_offset(0))[0], 1)  # schema_version
        off = root + field_offset(8)  # Checkpoint.checksum, the 9th field
        stored = struct.unpack_from("<I", b, off)[0]
        b[off:off + 4] = b"\0\0\0\0"
        self.assertEqual(stored, zlib.crc32(bytes(b)))


class HeaderFacts(unittest.TestCase):
    """dia.Status and the ABI major the module loads are copies of include/dia.h's facts
    (Python cannot include a C header): each is compared with the header here, and the
    status names with libdia's dia_status_string, so a status added to dia.h without the
    Python twin fails this test."""

    HEADER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "include", "dia.h")

    def header(self):
        with open(self.HEADER) as f:
            return f.read()

    def header_statuses(self):
        m = re.search(r"typedef enum dia_status \{(.*?)\} dia_status;", self.header(), re.S)
        self.assertIsNotNone(m, "no 'typedef enum dia_status { ... } dia_status;' in dia.h")
        body = re.sub(r"/\*.*?\*/", "", m.group(1), flags=re.S)
        return {name: int(value) for name, value in re.findall(r"\b(DIA_\w+)\s*=\s*(\d+)", body)}

    def test_status_matches_header(self):
        header = self.header_statuses()
        self.assertGreaterEqual(len(header), 11)
        python = {("DIA_OK" if s.name == "OK" else "DIA_ERR_" + s.name): int(s) for s in dia.Status}
        self.assertEqual(python, header)

    def test_status_names_match_library(self):
        lib = dia._load_library()
        for name, value in self.header_statuses().items():
            self.assertEqual(lib.dia_status_string(value).decode(), name)
        self.assertEqual(lib.dia_status_string(max(self.header_statuses().values()) + 1).decode(),
                         "DIA_ERR_UNKNOWN_STATUS")

    def test_abi_major_matches_header(self):
        major = re.search(r"^#define DIA_VERSION_MAJOR +(\d+)", self.header(), re.M)
        self.assertIsNotNone(major)
        with open(dia.__file__) as f:
            src = f.read()
        self.assertIn(f'soname = "libdia.so.{major.group(1)}"', src)
        self.assertTrue(dia.version().startswith(major.group(1) + "."), dia.version())


if __name__ == "__main__":
    unittest.main()
