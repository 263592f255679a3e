"""docs/CHECKPOINT.md's claim: another language reads a .dia with only the schema. Generates
Python readers with flatc at test time and reads a checkpoint written by the C++ writer.
Then (ARCHITECTURE.md: "store what another language needs to reproduce an action without
our code") a numpy sampler written from SPEC 2-3, docs/CHECKPOINT.md and docs/RNG.md alone
reproduces libdia's actions and chains from the file.

Needs Debian's python3-flatbuffers (the FlatBuffers Python runtime); skipped without it.
Run from ctest (tests/runtime/checkpoint.cmake sets FLATC, DIA_FBS, DIA_MAKE_CHECKPOINT,
and DIA_LIBRARY + PYTHONPATH for the comparison with libdia)."""

import importlib
import os
import shutil
import subprocess
import sys
import tempfile
import unittest
import zlib

import numpy as np

FLATC = os.environ.get("FLATC")
FBS = os.environ.get("DIA_FBS")
MAKE_CHECKPOINT = os.environ.get("DIA_MAKE_CHECKPOINT")


def cosine_betas(K):
    """DPPO's cosine_beta_schedule (numpy), as SPEC 3 states it."""
    steps = K + 1
    x = np.linspace(0, steps, steps)
    abar = np.cos(((x / steps) + 0.008) / 1.008 * np.pi * 0.5) ** 2
    abar = abar / abar[0]
    return np.clip(1 - abar[1:] / abar[:-1], 0, 0.999)


class GeneratedPythonReader(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        try:
            importlib.import_module("flatbuffers")
        except ImportError:
            raise unittest.SkipTest("python3-flatbuffers is not installed")
        if not (FLATC and FBS and MAKE_CHECKPOINT):
            raise unittest.SkipTest("FLATC / DIA_FBS / DIA_MAKE_CHECKPOINT not set (run via ctest)")
        cls.tmp = tempfile.mkdtemp(prefix="dia_fbpy_")
        subprocess.run([FLATC, "--python", "-o", os.path.join(cls.tmp, "gen"), FBS], check=True)
        sys.path.insert(0, os.path.join(cls.tmp, "gen"))
        cls.Checkpoint = importlib.import_module("dia_fb.Checkpoint").Checkpoint
        cls.Activation = importlib.import_module("dia_fb.Activation").Activation
        cls.path = os.path.join(cls.tmp, "avoid.dia")
        # The Avoid configuration with critics and a final clip: every table present.
        subprocess.run([MAKE_CHECKPOINT, cls.path, "--preset", "avoid", "--seed", "1",
                        "--critics", "--final-clip", "1", "--obs-range", "-2", "3"], check=True)
        cls.buf = open(cls.path, "rb").read()
        cls.ck = cls.Checkpoint.GetRootAs(cls.buf, 0)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_identifier_version_and_checksum(self):
        self.assertTrue(self.Checkpoint.CheckpointBufferHasIdentifier(self.buf, 0))
        self.assertEqual(self.ck.SchemaVersion(), 1)  # no schema-2 feature: the writer stores 1
        # Checksum: CRC-32 of the file with the field's 4 bytes zeroed. Find the field through
        # the generated table's vtable lookup.
        tab = self.ck._tab
        off = tab.Offset(20)  # vtable slot of the 9th field, Checkpoint.checksum
        self.assertNotEqual(off, 0)
        pos = tab.Pos + off
        b = bytearray(self.buf)
        b[pos:pos + 4] = b"\0\0\0\0"
        self.assertEqual(self.ck.Checksum(), zlib.crc32(bytes(b)))

    def test_dimensions_metadata_normalisation(self):
        d = self.ck.Dimensions()
        self.assertEqual((d.ObsDim(), d.ActionDim(), d.HorizonSteps(), d.ActSteps(), d.CondSteps()),
                         (4, 2, 4, 4, 1))
        self.assertEqual(self.ck.Metadata().TaskName(), b"avoid")
        n = self.ck.Normalization()
        np.testing.assert_array_equal(n.ObsMinAsNumpy(), np.full(4, -2, np.float32))
        np.testing.assert_array_equal(n.ObsMaxAsNumpy(), np.full(4, 3, np.float32))
        self.assertEqual(n.ActionMinLength(), 2)

    def test_ddpm(self):
        q = self.ck.Ddpm()
        self.assertEqual((q.DenoisingSteps(), q.FtDenoisingSteps()), (20, 10))
        np.testing.assert_allclose(q.BetasAsNumpy(), cosine_betas(20), rtol=1e-6)
        abar = np.cumprod(1 - cosine_betas(20))
        np.testing.assert_allclose(q.AlphasCumprodAsNumpy(), abar, rtol=1e-6)
        np.testing.assert_allclose(q.AlphasCumprodPrevAsNumpy(), np.r_[1.0, abar[:-1]], rtol=1e-6)
        self.assertEqual(q.FinalActionClipValue(), 1.0)
        self.assertEqual(q.DenoisedClipValue(), 1.0)  # schema default, not stored
        self.assertEqual(q.RandnClipValue(), 3.0)

    def test_actor_layers_as_documented(self):
        A, O = 4 * 2, 1 * 4
        for actor in (self.ck.ActorPretrained(), self.ck.ActorFinetuned()):
            td = actor.TimeDim()
            self.assertEqual(td, 16)
            self.assertEqual((actor.TimeFc1().InFeatures(), actor.TimeFc1().OutFeatures()), (td, 2 * td))
            mlp = actor.Mlp()
            self.assertTrue(mlp.ResidualStyle())
            self.assertEqual(mlp.Activation(), self.Activation.ReLU)
            self.assertEqual(mlp.LayersLength(), 4)  # [512]^3 residual: Linear, one block, Linear
            widths = [(mlp.Layers(i).InFeatures(), mlp.Layers(i).OutFeatures()) for i in range(4)]
            self.assertEqual(widths, [(A + td + O, 512), (512, 512), (512, 512), (512, A)])
            for i in range(4):
                l = mlp.Layers(i)
                W = l.WeightAsNumpy().reshape(l.OutFeatures(), l.InFeatures())  # row-major [out x in]
                bound = 1 / np.sqrt(l.InFeatures())  # nn.Linear init
                self.assertLessEqual(float(np.abs(W).max()), bound)
                self.assertEqual(l.BiasLength(), l.OutFeatures())
        # Fresh from make_random_model the fine-tuned actor is a copy.
        np.testing.assert_array_equal(self.ck.ActorPretrained().Mlp().Layers(1).WeightAsNumpy(),
                                      self.ck.ActorFinetuned().Mlp().Layers(1).WeightAsNumpy())

    def test_critics(self):
        c = self.ck.Critics()
        self.assertIsNotNone(c.Value())
        self.assertEqual(c.Value().Layers(0).InFeatures(), 4)
        self.assertEqual(c.QHeadsLength(), 2)
        self.assertEqual(c.QTargetHeadsLength(), 2)
        self.assertEqual(c.QHeads(0).Layers(0).InFeatures(), 4 + 8)
        v = c.InnerValue()
        self.assertEqual(v.Mlp().Layers(0).InFeatures(), 4 + 8 + v.TimeDim())
        last = v.Mlp().Layers(v.Mlp().LayersLength() - 1)
        self.assertEqual(last.OutFeatures(), 1)


# ---- a sampler from the documents alone -------------------------------------------------

M32 = np.uint64(0xFFFFFFFF)


def philox4x32_10(ctr, key):
    """docs/RNG.md section 1, vectorised over the rows of ctr (n x 4, uint64 holding u32)."""
    c = [ctr[:, i].astype(np.uint64) for i in range(4)]
    k0, k1 = np.uint64(key[0]), np.uint64(key[1])
    for _ in range(10):
        p0 = np.uint64(0xD2511F53) * c[0]
        p1 = np.uint64(0xCD9E8D57) * c[2]
        c = [(p1 >> np.uint64(32)) ^ c[1] ^ k0, p1 & M32, (p0 >> np.uint64(32)) ^ c[3] ^ k1, p0 & M32]
        k0 = (k0 + np.uint64(0x9E3779B9)) & M32
        k1 = (k1 + np.uint64(0xBB67AE85)) & M32
    return np.stack(c, axis=1)


def runtime_noise(seed, call, draw, count):
    """docs/RNG.md section 3: element e of draw j of call c."""
    groups = (count + 3) // 4
    ctr = np.zeros((groups, 4), dtype=np.uint64)
    ctr[:, 0] = call & 0xFFFFFFFF
    ctr[:, 1] = call >> 32
    ctr[:, 2] = draw
    ctr[:, 3] = 0x52540000 | np.arange(groups, dtype=np.uint64)
    w = philox4x32_10(ctr, (seed & 0xFFFFFFFF, seed >> 32)).astype(np.float64)
    out = np.empty((groups, 4), dtype=np.float32)
    for a, b, lanes in ((0, 1, (0, 1)), (2, 3, (2, 3))):
        r = np.sqrt(-2.0 * np.log((w[:, a] + 1.0) * 2.0 ** -32))
        phi = 2.0 * np.pi * (w[:, b] * 2.0 ** -32)
        out[:, lanes[0]] = (r * np.cos(phi)).astype(np.float32)
        out[:, lanes[1]] = (r * np.sin(phi)).astype(np.float32)
    return out.reshape(-1)[:count]


def mish(x):
    return x * np.tanh(np.logaddexp(0.0, x))


def act_fn(a):
    return mish if a == 0 else (lambda x: np.maximum(x, 0.0))


def linear(l):
    W = l.WeightAsNumpy().astype(np.float64).reshape(l.OutFeatures(), l.InFeatures())
    return W, l.BiasAsNumpy().astype(np.float64)


def mlp_forward(mlp, x):
    """docs/CHECKPOINT.md, "Mlp": DPPO's ResidualMLP or MLP."""
    act = act_fn(mlp.Activation())
    layers = [linear(mlp.Layers(i)) for i in range(mlp.LayersLength())]
    if mlp.ResidualStyle():
        W, b = layers[0]
        x = W @ x + b
        for (W1, b1), (W2, b2) in zip(layers[1:-1:2], layers[2:-1:2]):
            x = x + W2 @ act(W1 @ act(x) + b1) + b2
        W, b = layers[-1]
        return W @ x + b
    for W, b in layers[:-1]:
        x = act(W @ x + b)
    W, b = layers[-1]
    return W @ x + b


def time_embedding(dmlp, t):
    d = dmlp.TimeDim()
    half = d // 2
    f = np.exp(-np.arange(half) * np.log(10000.0) / (half - 1))
    e = np.concatenate([np.sin(t * f), np.cos(t * f)])
    W1, b1 = linear(dmlp.TimeFc1())
    W2, b2 = linear(dmlp.TimeFc2())
    return W2 @ mish(W1 @ e + b1) + b2


def reference_chain(ck, obs_raw, seed, call, deterministic):
    """SPEC 1 and 3 on the file's constants: raw actions (Ta, Da) and the chain."""
    d, n, q = ck.Dimensions(), ck.Normalization(), ck.Ddpm()
    Ta, Da, K, K_ft = d.HorizonSteps(), d.ActionDim(), q.DenoisingSteps(), q.FtDenoisingSteps()
    A = Ta * Da
    omin, omax = n.ObsMinAsNumpy().astype(np.float64), n.ObsMaxAsNumpy().astype(np.float64)
    rng_o = omax - omin
    o = np.asarray(obs_raw, np.float64).reshape(d.CondSteps(), d.ObsDim())
    o = np.where(rng_o > 0, 2 * (o - omin) / np.where(rng_o > 0, rng_o, 1) - 1, 0.0)
    o = np.clip(o, -10, 10).reshape(-1)
    betas = q.BetasAsNumpy().astype(np.float64)
    # docs/CHECKPOINT.md: the step coefficients come from the betas alone, in double.
    abar = np.cumprod(1 - betas)
    prev = np.r_[1.0, abar[:-1]]
    rc, dc = q.RandnClipValue(), q.DenoisedClipValue()
    x = np.clip(runtime_noise(seed, call, 0, A).astype(np.float64), -rc, rc)
    chain = []
    for k in range(K):
        t = K - 1 - k
        if t == K_ft - 1:
            chain.append(x.copy())
        actor = ck.ActorFinetuned() if t < K_ft else ck.ActorPretrained()
        eps = mlp_forward(actor.Mlp(), np.concatenate([x, time_embedding(actor, t), o]))
        x0 = np.clip(np.sqrt(1 / abar[t]) * x - np.sqrt(1 / abar[t] - 1) * eps, -dc, dc)
        mu = (betas[t] * np.sqrt(prev[t]) / (1 - abar[t]) * x0
              + (1 - prev[t]) * np.sqrt(1 - betas[t]) / (1 - abar[t]) * x)
        std = np.exp(0.5 * np.log(max(betas[t] * (1 - prev[t]) / (1 - abar[t]), 1e-20)))
        if deterministic:
            s = 0.0 if t == 0 else max(std, 1e-3)
        else:
            s = max(std, q.MinSamplingDenoisingStd())
        x = mu + (s * np.clip(runtime_noise(seed, call, 1 + k, A), -rc, rc) if s > 0 else 0.0)
        if t < K_ft:
            chain.append(x.copy())
    clip = q.FinalActionClipValue()
    if clip is not None:
        x = np.clip(x, -clip, clip)
    amin, amax = n.ActionMinAsNumpy().astype(np.float64), n.ActionMaxAsNumpy().astype(np.float64)
    raw = (x.reshape(Ta, Da) + 1) / 2 * (amax - amin) + amin
    return raw, np.stack(chain).reshape(K_ft + 1, Ta, Da)


class NumpyReferenceSampler(unittest.TestCase):
    """Reads with the generated code, samples with numpy, compares with libdia."""

    @classmethod
    def setUpClass(cls):
        GeneratedPythonReader.setUpClass.__func__(cls)
        try:
            import dia  # noqa: F401  (the ctypes binding; needs DIA_LIBRARY)
            dia.library_path()
        except (ImportError, OSError) as e:
            raise unittest.SkipTest(f"libdia binding unavailable: {e}")
        cls.dia = dia

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_philox_known_answers(self):
        # Random123's vector and docs/RNG.md's worked example.
        w = philox4x32_10(np.zeros((1, 4), np.uint64), (0, 0))[0]
        self.assertEqual([int(v) for v in w], [0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8])
        np.testing.assert_array_equal(
            runtime_noise(0, 0, 0, 8),
            np.array([-0.0798951536, 0.765048504, 1.88579357, 0.875559568, -1.3301605,
                      0.0581085496, 1.12840271, 0.704280913], np.float32))

    def test_actions_and_chains_match_libdia(self):
        policy = self.dia.Policy.load(self.path)
        worst = 0.0
        for deterministic in (True, False):
            with self.dia.Session(policy, seed=11, deterministic=deterministic) as s:
                for call in range(4):
                    obs = np.linspace(-2.5, 3.5, 4) * (1 + 0.1 * call)  # also beyond the range
                    a, chain = s.act_chain(obs)
                    ra, rchain = reference_chain(self.ck, obs, 11, call, deterministic)
                    worst = max(worst, float(np.max(np.abs(a - ra))),
                                float(np.max(np.abs(chain - rchain))))
                    # float32 kernels vs a float64 reference through 20 steps: measured
                    # max difference 4.9e-7 on this checkpoint; 1e-5 leaves a 20x margin.
                    np.testing.assert_allclose(a, ra, rtol=0, atol=1e-5)
                    np.testing.assert_allclose(chain, rchain, rtol=0, atol=1e-5)
        print(f"\nnumpy reference vs libdia: max abs difference {worst:.3g}")
        policy.close()


if __name__ == "__main__":
    unittest.main()
