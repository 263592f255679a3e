"""`dia import-dppo` against a torch reference sampler (issue 11 item 4).

Each case builds a DPPO-layout state dict in torch (parameter names as
../shared/docs/DPPO_CHECKPOINT.md lists them), saves it as DPPO does (torch.save of
{"epoch", "model", "ema"} or {"itr", "model"}), writes a Hydra-style config with DPPO's
interpolations and a normalization.npz, runs `dia import-dppo`, and compares libdia's
deterministic and exploring samples (tests/dppo/dppo_act_dump.cpp) with a sampler written
here from SPEC 3 and DPPO_CHECKPOINT.md, which reads the DPPO keys directly (float64).

Environment: DIA_PROGRAM (the dia program), DIA_DPPO_ACT_DUMP. Exits 77 (ctest: skipped)
when torch is not importable.
"""

import argparse
import importlib.util
import math
import os
import struct
import subprocess
import sys
import tempfile
import unittest

try:
    import numpy as np
    import torch
    import torch.nn.functional as F
    import yaml  # noqa: F401  (the importer needs it; fail here with the same message)
except ImportError as e:  # pragma: no cover
    print(f"SKIP: {e}: apt-get install python3-torch python3-yaml (scripts/install-deps.sh)")
    sys.exit(77)

HERE = os.path.dirname(os.path.abspath(__file__))
DIA = os.environ.get("DIA_PROGRAM", "dia")
DUMP = os.environ.get("DIA_DPPO_ACT_DUMP", "dppo_act_dump")
# Normalised units. 1e-5 in issue 11, when the runtime formed the step coefficients from the
# stored float32 alphas_cumprod; since they come from the betas in double (issue 13 item 6)
# and schedule() below does the same, the largest difference over these cases is 9.3e-7
# (K = 100, default AVX2 build), and the old coefficients would be 2.5e-5 off at K = 100.
TOL = 3e-6


# ---- DPPO-layout state dicts ----------------------------------------------------------

def linear(sd, key, out_f, in_f, g):
    bound = 1.0 / math.sqrt(in_f)  # nn.Linear's default initialisation range
    sd[key + ".weight"] = (torch.rand(out_f, in_f, generator=g) * 2 - 1) * bound
    sd[key + ".bias"] = (torch.rand(out_f, generator=g) * 2 - 1) * bound


def layer_norm(sd, key, width, g):
    sd[key + ".weight"] = 1 + 0.2 * torch.randn(width, generator=g)
    sd[key + ".bias"] = 0.2 * torch.randn(width, generator=g)


def mlp_params(sd, prefix, dims, residual, layernorm, g):
    if residual:
        h, nb = dims[1], (len(dims) - 3) // 2
        linear(sd, prefix + "layers.0", h, dims[0], g)
        for b in range(nb):
            linear(sd, f"{prefix}layers.{1 + b}.l1", h, h, g)
            linear(sd, f"{prefix}layers.{1 + b}.l2", h, h, g)
            if layernorm:
                layer_norm(sd, f"{prefix}layers.{1 + b}.norm1", h, g)
                layer_norm(sd, f"{prefix}layers.{1 + b}.norm2", h, g)
        linear(sd, f"{prefix}layers.{1 + nb}", dims[-1], h, g)
    else:
        for i in range(len(dims) - 1):
            linear(sd, f"{prefix}moduleList.{i}.linear_1", dims[i + 1], dims[i], g)
            if layernorm and i < len(dims) - 2:
                layer_norm(sd, f"{prefix}moduleList.{i}.norm_1", dims[i + 1], g)


def actor_params(sd, prefix, c, g):
    d, A, O = c["time_dim"], c["horizon"] * c["action_dim"], c["obs_dim"] * c["cond_steps"]
    linear(sd, prefix + "time_embedding.1", 2 * d, d, g)
    linear(sd, prefix + "time_embedding.3", d, 2 * d, g)
    cond_w = O
    if c.get("cond_mlp_dims"):
        mlp_params(sd, prefix + "cond_mlp.", [O] + c["cond_mlp_dims"], False, False, g)
        cond_w = c["cond_mlp_dims"][-1]
    mlp_params(sd, prefix + "mlp_mean.", [A + d + cond_w] + c["mlp_dims"] + [A], c["residual"],
               c.get("layernorm", False), g)


# ---- the reference: DPPO's forward and sampler on the state dict ----------------------

ACT = {"Mish": F.mish, "ReLU": F.relu, "ELU": F.elu, "GELU": F.gelu, "Tanh": torch.tanh,
       "Softplus": F.softplus}


def ref_mlp(sd, prefix, x, residual, act, layernorm):
    lin = lambda k, v: F.linear(v, sd[k + ".weight"], sd[k + ".bias"])  # noqa: E731
    if residual:
        nb = sum(1 for k in sd if k.startswith(prefix + "layers.") and k.endswith(".l1.weight"))
        x = lin(prefix + "layers.0", x)
        for b in range(nb):
            p = f"{prefix}layers.{1 + b}"
            y = x
            if layernorm:
                y = F.layer_norm(y, y.shape[-1:], sd[p + ".norm1.weight"], sd[p + ".norm1.bias"], 1e-6)
            y = lin(p + ".l1", act(y))
            if layernorm:
                y = F.layer_norm(y, y.shape[-1:], sd[p + ".norm2.weight"], sd[p + ".norm2.bias"], 1e-6)
            x = x + lin(p + ".l2", act(y))
        return lin(f"{prefix}layers.{1 + nb}", x)
    n = sum(1 for k in sd if k.startswith(prefix + "moduleList.") and k.endswith("linear_1.weight"))
    for i in range(n):
        p = f"{prefix}moduleList.{i}"
        x = lin(p + ".linear_1", x)
        if i < n - 1:
            if layernorm:
                x = F.layer_norm(x, x.shape[-1:], sd[p + ".norm_1.weight"], sd[p + ".norm_1.bias"], 1e-5)
            x = act(x)
    return x


def ref_eps(sd, prefix, c, x, t, obs):
    d = c["time_dim"]
    half = d // 2
    f = torch.exp(torch.arange(half, dtype=torch.float64) * -(math.log(10000) / (half - 1)))
    e = torch.cat([torch.sin(t * f), torch.cos(t * f)])
    e = F.linear(e, sd[prefix + "time_embedding.1.weight"], sd[prefix + "time_embedding.1.bias"])
    e = F.linear(F.mish(e), sd[prefix + "time_embedding.3.weight"], sd[prefix + "time_embedding.3.bias"])
    act = ACT[c["activation"]]
    cond = obs
    if c.get("cond_mlp_dims"):
        cond = ref_mlp(sd, prefix + "cond_mlp.", obs, False, act, False)
    h = torch.cat([x, e, cond])
    return ref_mlp(sd, prefix + "mlp_mean.", h, c["residual"], act, c.get("layernorm", False))


def schedule(K):
    """SPEC 3's cosine schedule as DPPO stores it (cosine_beta_schedule: float64 numpy cast
    to float32 betas), with DPPO's formulas then evaluated in float64 on those betas:
    abar = cumprod(1 - betas), abar_prev = [1, abar[:-1]]. This is what dia computes
    (runtime/ddpm.h, issue 13 item 6). DPPO itself forms abar and the coefficients in
    float32 torch, which puts its own coefficients up to ~1.5e-5 relative off these values
    at K = 100 (1 - abar is small at t = 0..2); that is float32 noise, not the schedule."""
    n = K + 1
    u = np.linspace(0, n, n)
    ab = np.cos(((u / n) + 0.008) / 1.008 * np.pi * 0.5) ** 2
    ab = ab / ab[0]
    betas = np.clip(1 - ab[1:] / ab[:-1], 0, 0.999).astype(np.float32).astype(np.float64)
    abar = np.cumprod(1 - betas)
    abar_prev = np.concatenate([[1.0], abar[:-1]])
    return betas, abar, abar_prev


def ref_sample(sds, c, obs_n, noise, deterministic):
    """DPPO's VPGDiffusion DDPM loop (SPEC 3): actor on t >= K_ft, actor_ft on t < K_ft."""
    K, K_ft = c["K"], c.get("K_ft", 0)
    betas, abar, abar_prev = schedule(K)
    x = torch.tensor(noise[0], dtype=torch.float64)  # DPPO: the initial latent is not clipped
    rc = c.get("randn_clip", 10.0)
    for k in range(K):
        t = K - 1 - k
        sd, prefix = sds[1] if t < K_ft else sds[0]
        eps = ref_eps(sd, prefix, c, x, float(t), obs_n)
        x0 = math.sqrt(1 / abar[t]) * x - math.sqrt(1 / abar[t] - 1) * eps
        x0 = x0.clamp(-c.get("dclip", 1.0), c.get("dclip", 1.0))
        mu = (betas[t] * math.sqrt(abar_prev[t]) / (1 - abar[t])) * x0 + \
             ((1 - abar_prev[t]) * math.sqrt(1 - betas[t]) / (1 - abar[t])) * x
        var = betas[t] * (1 - abar_prev[t]) / (1 - abar[t])
        std = math.exp(0.5 * math.log(max(var, 1e-20)))
        if deterministic:
            std = 0.0 if t == 0 else max(std, 1e-3)
        else:
            std = max(std, c.get("min_std", 0.1))
        z = torch.tensor(noise[1 + k], dtype=torch.float64).clamp(-rc, rc)
        x = mu + std * z
    return x.numpy()


# ---- files as DPPO writes them --------------------------------------------------------

def write_case(tmp, c, g):
    A, O = c["horizon"] * c["action_dim"], c["obs_dim"] * c["cond_steps"]
    net = {"_target_": "model.diffusion.mlp_diffusion.DiffusionMLP", "time_dim": c["time_dim"],
           "mlp_dims": c["mlp_dims"], "activation_type": c["activation"],
           "residual_style": c["residual"], "cond_dim": "${eval:'${obs_dim} * ${cond_steps}'}",
           "horizon_steps": "${horizon_steps}", "action_dim": "${action_dim}"}
    if c.get("cond_mlp_dims"):
        net["cond_mlp_dims"] = c["cond_mlp_dims"]
    if c.get("layernorm"):
        net["use_layernorm"] = True
    cfg = {"name": f"{c['name']}_${{horizon_steps}}", "logdir": "${oc.env:DPPO_LOG_DIR}/x",
           "env_name": c["name"], "obs_dim": c["obs_dim"], "action_dim": c["action_dim"],
           "horizon_steps": c["horizon"], "cond_steps": c["cond_steps"],
           "denoising_steps": c["K"], "act_steps": c.get("act_steps", c["horizon"])}
    model = {"horizon_steps": "${horizon_steps}", "obs_dim": "${obs_dim}",
             "action_dim": "${action_dim}", "denoising_steps": "${denoising_steps}",
             "device": "cuda:0"}
    for key, ck in (("randn_clip_value", "randn_clip"), ("final_action_clip_value", "final_clip"),
                    ("min_sampling_denoising_std", "min_std"), ("denoised_clip_value", "dclip")):
        if ck in c:
            model[key] = c[ck]
    sd = {}
    if c.get("K_ft") is not None:  # fine-tuned
        cfg["ft_denoising_steps"] = c["K_ft"]
        model["_target_"] = "model.diffusion.diffusion_ppo.PPODiffusion"
        model["ft_denoising_steps"] = "${ft_denoising_steps}"
        model["actor"] = net
        model["critic"] = {"_target_": "model.common.critic.CriticObs", "cond_dim": O,
                           "mlp_dims": [16, 16, 16], "activation_type": "Mish", "residual_style": True}
        actor_params(sd, "actor.", c, g)
        actor_params(sd, "actor_ft.", c, g)
        for k in [k for k in sd if k.startswith("actor.")]:
            sd["network." + k[len("actor."):]] = sd[k].clone()  # DPPO's redundant copy
        mlp_params(sd, "critic.Q1.", [O, 16, 16, 16, 1], True, False, g)
        ckpt = {"itr": 7, "model": sd}
        sds = ((sd, "actor."), (sd, "actor_ft."))
    else:
        model["_target_"] = "model.diffusion.diffusion.DiffusionModel"
        model["network"] = net
        raw = {}
        actor_params(raw, "network.", c, g)
        ema = {k: v + 0.01 * torch.randn(v.shape, generator=g) for k, v in raw.items()}
        ckpt = {"epoch": 500, "model": raw, "ema": ema}
        sds = ((ema, "network."), (ema, "network."))
    cfg["model"] = model
    paths = {k: os.path.join(tmp, f) for k, f in
             (("ckpt", "state_500.pt"), ("cfg", "config.yaml"), ("norm", "normalization.npz"),
              ("out", "policy.dia"))}
    torch.save(ckpt, paths["ckpt"])
    with open(paths["cfg"], "w") as f:
        yaml.safe_dump(cfg, f)
    rng = np.random.default_rng(c["K"])
    lo_o = rng.uniform(-2, 0, c["obs_dim"]).astype(np.float32)
    lo_a = rng.uniform(-1, 0, c["action_dim"]).astype(np.float32)
    norm = {"obs_min": lo_o, "obs_max": lo_o + rng.uniform(0.5, 3, c["obs_dim"]).astype(np.float32),
            "action_min": lo_a, "action_max": lo_a + rng.uniform(0.5, 2, c["action_dim"]).astype(np.float32)}
    np.savez(paths["norm"], **norm)
    double_sds = tuple(({k: v.double() for k, v in s.items()}, p) for s, p in sds)
    return paths, norm, double_sds


def run_import(paths, *extra):
    return subprocess.run([DIA, "import-dppo", paths["ckpt"], "--config", paths["cfg"],
                           "--normalization", paths["norm"], "--out", paths["out"], *extra],
                          capture_output=True, text=True)


def parse_dump(text, A):
    noise, det, exp, critic = {}, {}, {}, []
    for line in text.splitlines():
        w = line.split()
        if w[0] == "critic":
            critic.append((int(w[2]), int(w[3]), np.array([float.fromhex(v) for v in w[4:]])))
        elif w[0] == "noise":
            noise.setdefault(int(w[1]), {})[int(w[2])] = [float.fromhex(v) for v in w[3:]]
        else:
            vals = [float.fromhex(v) for v in w[2:]]
            (det if w[0] == "det" else exp)[int(w[1])] = (np.array(vals[:A]), np.array(vals[A:]))
    return noise, det, exp, critic


CASES = {
    # DPPO's Avoid network (cfg/d3il/pretrain/avoid_m1): [512]^3 residual ReLU, K 20.
    "avoid": dict(name="avoid_m1", obs_dim=4, action_dim=2, horizon=4, cond_steps=1, K=20,
                  time_dim=16, mlp_dims=[512, 512, 512], activation="ReLU", residual=True),
    # robomimic-style fine-tuned run: Mish residual, history 2, K 100 / K_ft 10, critic.
    "robomimic": dict(name="lift", obs_dim=19, action_dim=7, horizon=4, cond_steps=2, K=100,
                      K_ft=10, time_dim=16, mlp_dims=[64, 64, 64], activation="Mish",
                      residual=True, randn_clip=3.0, final_clip=1.0, min_std=0.1, act_steps=2),
    # FurnitureBench-style: observation encoder + LayerNorm, K 100 / K_ft 5.
    "furniture": dict(name="lamp_low_dim", obs_dim=44, action_dim=10, horizon=8, cond_steps=1,
                      K=100, K_ft=5, time_dim=32, mlp_dims=[64, 64, 64, 64, 64],
                      cond_mlp_dims=[48, 16], layernorm=True, activation="Mish", residual=True,
                      randn_clip=3.0, min_std=0.04),
}
# DPPO's plain MLP head (residual_style False) with LayerNorm, and the other activations.
for _act in ("GELU", "ELU", "Tanh", "Softplus"):
    CASES["mlp_" + _act] = dict(name="mlp", obs_dim=5, action_dim=3, horizon=2, cond_steps=1,
                                K=8, time_dim=8, mlp_dims=[24, 20], activation=_act,
                                residual=False, layernorm=_act == "GELU",
                                cond_mlp_dims=[12, 6] if _act == "Tanh" else None)


class ImportMatchesReference(unittest.TestCase):
    def check_case(self, key, n_calls=6, seed=11):
        c = CASES[key]
        g = torch.Generator().manual_seed(sum(map(ord, key)))
        with tempfile.TemporaryDirectory() as tmp:
            paths, norm, sds = write_case(tmp, c, g)
            r = run_import(paths)
            self.assertEqual(r.returncode, 0, r.stderr + r.stdout)
            O, A = c["obs_dim"] * c["cond_steps"], c["horizon"] * c["action_dim"]
            rng = np.random.default_rng(5)
            lo = np.tile(norm["obs_min"], c["cond_steps"])
            hi = np.tile(norm["obs_max"], c["cond_steps"])
            obs = (lo + (hi - lo) * rng.uniform(-0.1, 1.1, (n_calls, O))).astype(np.float32)
            obs_file = os.path.join(tmp, "obs.bin")
            obs.tofile(obs_file)
            d = subprocess.run([DUMP, paths["out"], obs_file, str(n_calls), str(seed)],
                               capture_output=True, text=True)
            self.assertEqual(d.returncode, 0, d.stderr)
            noise, det, exp, critic = parse_dump(d.stdout, A)
        if c.get("K_ft") is not None:
            # The critic, DPPO's CriticObs ResidualMLP [O, 16, 16, 16, 1], in dia's layer order.
            sd = sds[0][0]
            order = ["critic.Q1.layers.0", "critic.Q1.layers.1.l1", "critic.Q1.layers.1.l2",
                     "critic.Q1.layers.2"]
            self.assertEqual(len(critic), len(order))
            for (out_f, in_f, vals), k in zip(critic, order):
                want = torch.cat([sd[k + ".weight"].flatten(), sd[k + ".bias"]]).float().numpy()
                self.assertEqual((out_f, in_f), tuple(sd[k + ".weight"].shape), k)
                np.testing.assert_array_equal(vals, want, k)
        else:
            self.assertEqual(critic, [])
        rc = c.get("randn_clip", 10.0)
        a_lo = np.tile(norm["action_min"], c["horizon"]).astype(np.float64)
        a_hi = np.tile(norm["action_max"], c["horizon"]).astype(np.float64)
        compared, worst = 0, 0.0
        for j in range(n_calls):
            # DPPO's wrapper scaling, in float32 as the wrapper's arrays are.
            o = 2 * ((obs[j] - lo) / (hi - lo + np.float32(1e-6)) - np.float32(0.5))
            o = torch.tensor(o.astype(np.float32), dtype=torch.float64)
            z = [noise[j][k] for k in range(c["K"] + 1)]
            if max(abs(v) for v in z[0]) > rc:
                continue  # the runtime clips the initial latent, DPPO does not (IMPORT_DPPO.md)
            for mode, got in (("det", det), ("exp", exp)):
                want = ref_sample(sds, c, o, z, mode == "det")
                latent, raw = got[j]
                err = float(np.max(np.abs(latent - want)))
                worst = max(worst, err)
                self.assertLessEqual(err, TOL, f"{key} {mode} call {j}: |libdia - torch| = {err:.3g}")
                fc = c.get("final_clip")
                a = np.clip(want, -fc, fc) if fc else want
                want_raw = (a + 1) / 2 * (a_hi - a_lo) + a_lo
                self.assertLessEqual(float(np.max(np.abs(raw - want_raw) / (a_hi - a_lo))), TOL,
                                     f"{key} {mode} call {j}: raw action")
            compared += 1
        self.assertGreaterEqual(compared, n_calls - 2, "too many calls skipped")
        print(f"{key}: {compared} calls x 2 modes, max |libdia - torch| = {worst:.2e} (normalised)")

    def test_avoid_pretrained_ema(self):
        self.check_case("avoid", n_calls=4)

    def test_robomimic_finetuned_k100(self):
        self.check_case("robomimic")

    def test_furniture_cond_mlp_layernorm_k100(self):
        self.check_case("furniture")

    def test_mlp_head_layernorm_gelu(self):
        self.check_case("mlp_GELU")

    def test_mlp_head_elu(self):
        self.check_case("mlp_ELU")

    def test_mlp_head_tanh_cond_mlp(self):
        self.check_case("mlp_Tanh")

    def test_mlp_head_softplus(self):
        self.check_case("mlp_Softplus")


def load_tool():
    """scripts/import_dppo.py as a module, so most bad-input cases run in this process
    (each `dia import-dppo` starts a Python that imports torch, seconds on a busy machine)."""
    spec = importlib.util.spec_from_file_location(
        "import_dppo", os.path.join(HERE, "..", "..", "scripts", "import_dppo.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class BadInputNamesTheKey(unittest.TestCase):
    """Each broken input fails with a message naming the key. Two cases go through the dia
    program (exit status, message on stderr, nothing written); the rest call the tool's
    convert() in this process, which is what the program runs."""

    tool = load_tool()

    def broken(self, key, mutate, expect, through_dia=False):
        c = dict(CASES[key])
        g = torch.Generator().manual_seed(3)
        with tempfile.TemporaryDirectory() as tmp:
            paths, _, _ = write_case(tmp, c, g)
            mutate(paths)
            if through_dia:
                r = run_import(paths)
                self.assertNotEqual(r.returncode, 0)
                self.assertIn(expect, r.stderr, r.stderr)
                self.assertFalse(os.path.exists(paths["out"]), "nothing may be written")
                return
            args = argparse.Namespace(checkpoint=paths["ckpt"], config=paths["cfg"],
                                      normalization=paths["norm"], weights="auto",
                                      act_steps=None, no_critic=False)
            with self.assertRaises(self.tool.ImportError_) as cm:
                self.tool.convert(args)
            self.assertIn(expect, str(cm.exception))

    def edit_ckpt(self, fn):
        def m(paths):
            ck = torch.load(paths["ckpt"], weights_only=True)
            fn(ck)
            torch.save(ck, paths["ckpt"])
        return m

    def edit_cfg(self, fn):
        def m(paths):
            with open(paths["cfg"]) as f:
                cfg = yaml.safe_load(f)
            fn(cfg)
            with open(paths["cfg"], "w") as f:
                yaml.safe_dump(cfg, f)
        return m

    def test_missing_key(self):
        self.broken("mlp_GELU", self.edit_ckpt(lambda ck: ck["ema"].pop("network.mlp_mean.moduleList.1.linear_1.weight")),
                    "network.mlp_mean.moduleList.1.linear_1.weight", through_dia=True)

    def test_missing_layernorm_key(self):
        self.broken("furniture", self.edit_ckpt(lambda ck: ck["model"].pop("actor_ft.mlp_mean.layers.2.norm2.bias")),
                    "actor_ft.mlp_mean.layers.2.norm2.bias")

    def test_wrong_shape(self):
        def f(ck):
            ck["ema"]["network.time_embedding.1.weight"] = torch.zeros(3, 3)
        self.broken("mlp_ELU", self.edit_ckpt(f), "network.time_embedding.1.weight")

    def test_unexpected_key(self):
        def f(ck):
            ck["ema"]["network.mlp_mean.extra.weight"] = torch.zeros(2, 2)
        self.broken("mlp_ELU", self.edit_ckpt(f), "network.mlp_mean.extra.weight")

    def test_unsupported_activation(self):
        self.broken("mlp_ELU", self.edit_cfg(lambda cfg: cfg["model"]["network"].update(activation_type="SiLU")),
                    "model.network.activation_type")

    def test_unsupported_ddim(self):
        self.broken("robomimic", self.edit_cfg(lambda cfg: cfg["model"].update(use_ddim=True)),
                    "model.use_ddim", through_dia=True)

    def test_missing_config_key(self):
        self.broken("robomimic", self.edit_cfg(lambda cfg: cfg["model"].pop("ft_denoising_steps") and cfg.pop("ft_denoising_steps")),
                    "model.ft_denoising_steps")

    def test_missing_normalization_key(self):
        def m(paths):
            z = dict(np.load(paths["norm"]))
            z.pop("obs_max")
            np.savez(paths["norm"], **z)
        self.broken("mlp_ELU", m, "obs_max")

    def test_not_a_checkpoint(self):
        def m(paths):
            with open(paths["ckpt"], "wb") as f:
                f.write(b"not a torch file")
        self.broken("mlp_ELU", m, "cannot read")


if __name__ == "__main__":
    unittest.main(verbosity=2)
