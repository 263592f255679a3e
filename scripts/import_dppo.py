#!/usr/bin/env python3
"""Reads a DPPO checkpoint for `dia import-dppo` (docs/IMPORT_DPPO.md).

Inputs, as DPPO writes them (../shared/docs/DPPO_CHECKPOINT.md):
  * state_N.pt: torch.save of {"epoch", "model", "ema"} (pre-training; the EMA weights are
    the policy, as DPPO's loader prefers them) or {"itr", "model"} (fine-tuning: keys
    actor.*, actor_ft.*, critic.*). Read with torch.load(weights_only=True): no pickle code
    runs.
  * the run's Hydra YAML (.hydra/config.yaml or the cfg/ file). ${a.b} and ${eval:'...'}
    interpolations are resolved here (arithmetic only); other resolvers (oc.env, now) are
    left alone unless a key the import needs depends on them, which is then an error.
  * normalization.npz with obs_min, obs_max, action_min, action_max.

The tool maps DPPO's parameter names onto dia's model (runtime/model.h) and checks every
shape. Output (directory --out): model.txt, a line-oriented description the C++ side parses,
validates (dia::checkpoint::validate) and writes as a .dia file; weights.bin, the float32
little-endian values it refers to by offset (in floats):
    dia-dppo 1
    source <text>
    task <text>
    dims <obs_dim> <action_dim> <horizon_steps> <act_steps> <cond_steps>
    ddpm <K> <K_ft> <denoised_clip> <randn_clip> <final_clip|none> <min_sampling_std> <min_logprob_std>
    obs_scaling dppo
    array <ddpm.betas|ddpm.alphas_cumprod|ddpm.alphas_cumprod_prev> <K> <offset>
    array <normalization.obs_min|obs_max|action_min|action_max> <count> <offset>
    dmlp <actor_pretrained|actor_finetuned> <time_dim>
    linear <name> <out> <in> <weight offset> <bias offset>      (time_fc1, time_fc2)
    mlp <name> <activation> <residual 0|1> <layers> <norms>     (name .mlp, .cond_mlp,
    linear <name>.layers[i] ...                                   or critics.value)
    norm <name>.layer_norms[i] <width> <eps> <weight offset> <bias offset>
    end
Errors (missing key, wrong shape, unsupported configuration) go to stderr naming the key,
exit status 1, and nothing is written to --out.
"""

import argparse
import ast
import os
import re
import sys

import numpy as np

ACTIVATIONS = {"Mish": 0, "ReLU": 1, "ELU": 2, "GELU": 3, "Tanh": 4, "Softplus": 5}
RESIDUAL_LN_EPS = 1e-6  # DPPO's TwoLayerPreActivationResNetLinear
MLP_LN_EPS = 1e-5  # nn.LayerNorm's default, DPPO's MLP norm_1


class ImportError_(Exception):
    pass


def fail(msg):
    raise ImportError_(msg)


# ---- Hydra / OmegaConf interpolation (the subset DPPO's configs use) -------------------

_INTERP = re.compile(r"\$\{([^${}]*)\}")


def _lookup(cfg, path):
    node = cfg
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            fail(f"config: interpolation ${{{path}}} refers to a missing key")
        node = node[part]
    return node


def _safe_eval(expr, where):
    """Arithmetic on numbers only (DPPO's ${eval:'${obs_dim} * ${cond_steps}'})."""
    ops = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Constant, ast.Add, ast.Sub, ast.Mult,
           ast.Div, ast.FloorDiv, ast.Mod, ast.Pow, ast.USub, ast.UAdd, ast.Call, ast.Name,
           ast.Load)
    tree = ast.parse(expr, mode="eval")
    for n in ast.walk(tree):
        if not isinstance(n, ops):
            fail(f"config: {where}: cannot evaluate '{expr}' (only arithmetic is supported)")
        if isinstance(n, ast.Name) and n.id not in ("round", "int", "float"):
            fail(f"config: {where}: unknown name '{n.id}' in '{expr}'")
    return eval(compile(tree, "<eval>", "eval"), {"__builtins__": {}},
                {"round": round, "int": int, "float": float})


def resolve(cfg, value, where, depth=0):
    if depth > 32:
        fail(f"config: {where}: interpolation too deep (a cycle?)")
    if not isinstance(value, str) or "${" not in value:
        return value
    m = re.fullmatch(r"\$\{eval:'(.*)'\}", value.strip())
    if m:
        inner = _INTERP.sub(lambda mm: str(resolve(cfg, "${" + mm.group(1) + "}", where, depth + 1)),
                            m.group(1))
        return _safe_eval(inner, where)
    whole = _INTERP.fullmatch(value.strip())
    if whole:
        key = whole.group(1)
        if ":" in key:
            fail(f"config: {where}: resolver ${{{key}}} is not supported here")
        return resolve(cfg, _lookup(cfg, key), key, depth + 1)

    def sub(mm):
        key = mm.group(1)
        if ":" in key:
            fail(f"config: {where}: resolver ${{{key}}} is not supported here")
        return str(resolve(cfg, _lookup(cfg, key), key, depth + 1))

    return _INTERP.sub(sub, value)


class Config:
    def __init__(self, root):
        self.root = root

    def get(self, path, default=None, required=False):
        node = self.root
        for part in path.split("."):
            if not isinstance(node, dict) or part not in node:
                if required:
                    fail(f"config: missing key '{path}'")
                return default
            node = node[part]
        return resolve(self.root, node, path)

    def num(self, path, default=None, required=False, kind=float):
        v = self.get(path, default, required)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            try:
                v = float(v)
            except (TypeError, ValueError):
                fail(f"config: '{path}' must be a number, got {v!r}")
        if kind is int:
            if float(v) != int(v):
                fail(f"config: '{path}' must be an integer, got {v!r}")
            return int(v)
        return float(v)


# ---- state dict access ----------------------------------------------------------------

class Weights:
    """The float tensors of one state dict, handed out by key with shape checks."""

    def __init__(self, sd, prefix, blob):
        self.sd, self.prefix, self.blob = sd, prefix, blob
        self.used = set()

    def check_all_used(self):
        """A parameter the mapping did not read means a network dia does not know."""
        for k in self.sd:
            if k.startswith(self.prefix) and k not in self.used:
                fail(f"checkpoint: unexpected key '{k}' (a layer this importer does not map; "
                     "is the config the checkpoint's own?)")

    def has(self, key):
        return self.prefix + key in self.sd

    def tensor(self, key, shape):
        full = self.prefix + key
        if full not in self.sd:
            fail(f"checkpoint: missing key '{full}'")
        t = self.sd[full]
        self.used.add(full)
        if tuple(t.shape) != tuple(shape):
            fail(f"checkpoint: '{full}' has shape {list(t.shape)}, expected {list(shape)}")
        a = t.detach().to("cpu").double().numpy().astype(np.float32).ravel()
        if not np.all(np.isfinite(a)):
            fail(f"checkpoint: '{full}' holds NaN or Inf")
        return self.blob.add(a)

    def linear(self, key, out_f, in_f, lines, name):
        w = self.tensor(key + ".weight", (out_f, in_f))
        b = self.tensor(key + ".bias", (out_f,))
        lines.append(f"linear {name} {out_f} {in_f} {w} {b}")

    def infer_out(self, key):
        full = self.prefix + key + ".weight"
        if full not in self.sd:
            fail(f"checkpoint: missing key '{full}'")
        t = self.sd[full]
        if t.dim() != 2:
            fail(f"checkpoint: '{full}' has shape {list(t.shape)}, expected a Linear weight [out, in]")
        return int(t.shape[0])


class Blob:
    def __init__(self):
        self.parts, self.size = [], 0

    def add(self, a):
        off = self.size
        self.parts.append(np.ascontiguousarray(a, dtype="<f4"))
        self.size += a.size
        return off


# ---- DDPM schedule ----------------------------------------------------------------------

def dppo_schedule(torch, K):
    """The schedule arrays exactly as DPPO holds them: its cosine_beta_schedule (SPEC 3) in
    float64 numpy, cast to float32, then alphas = 1 - betas, torch.cumprod and the shifted
    copy in float32. Storing these (rather than float32 roundings of the float64 products)
    keeps libdia within ~1e-6 of DPPO at K = 100; the float32 cumulative product alone moves
    the action by ~1.5e-5."""
    n = K + 1
    u = np.linspace(0, n, n)
    abar = np.cos(((u / n) + 0.008) / (1 + 0.008) * np.pi * 0.5) ** 2
    abar = abar / abar[0]
    betas = torch.tensor(np.clip(1 - abar[1:] / abar[:-1], 0, 0.999), dtype=torch.float32)
    ac = torch.cumprod(1.0 - betas, dim=0)
    prev = torch.cat([torch.ones(1), ac[:-1]])
    return betas.numpy(), ac.numpy(), prev.numpy()


# ---- networks -------------------------------------------------------------------------

def activation(cfg, key, default):
    name = cfg.get(key, default)
    if name not in ACTIVATIONS:
        fail(f"config: '{key}' = {name!r} is not supported (supported: {', '.join(ACTIVATIONS)})")
    return ACTIVATIONS[name]


def int_list(cfg, key, required=True):
    v = cfg.get(key, None, required)
    if v is None:
        return None
    if not isinstance(v, list) or not v or not all(isinstance(x, int) and x > 0 for x in v):
        fail(f"config: '{key}' must be a non-empty list of positive integers, got {v!r}")
    return v


def write_mlp(w, prefix, dims, act, residual, layernorm, lines, name):
    """DPPO's MLP (moduleList.<i>.linear_1 / norm_1) or ResidualMLP (layers.0, layers.<1+b>.l1
    /.l2 / norm1 / norm2, layers.<1+nb>) with dim_list `dims`, as dia's Mlp `name`."""
    body = []
    if residual:
        hidden = dims[1:-1]
        if len(set(hidden)) != 1 or len(hidden) % 2 != 1:
            fail(f"config: residual_style needs mlp_dims of one width and an odd count, got {hidden}")
        h, nb = hidden[0], (len(hidden) - 1) // 2
        w.linear(f"{prefix}layers.0", h, dims[0], body, f"{name}.layers[0]")
        for b in range(nb):
            w.linear(f"{prefix}layers.{1 + b}.l1", h, h, body, f"{name}.layers[{1 + 2 * b}]")
            w.linear(f"{prefix}layers.{1 + b}.l2", h, h, body, f"{name}.layers[{2 + 2 * b}]")
        w.linear(f"{prefix}layers.{1 + nb}", dims[-1], h, body, f"{name}.layers[{1 + 2 * nb}]")
        if w.has(f"{prefix}layers.{2 + nb}.weight"):
            fail(f"checkpoint: '{w.prefix}{prefix}layers.{2 + nb}.weight': a final LayerNorm "
                 "(use_layernorm_final) is not supported")
        norms = []
        if layernorm:
            for b in range(nb):
                for k in (1, 2):
                    nw = w.tensor(f"{prefix}layers.{1 + b}.norm{k}.weight", (h,))
                    nbias = w.tensor(f"{prefix}layers.{1 + b}.norm{k}.bias", (h,))
                    norms.append(f"norm {name}.layer_norms[{len(norms)}] {h} {RESIDUAL_LN_EPS!r} {nw} {nbias}")
        elif w.has(f"{prefix}layers.1.norm1.weight"):
            fail(f"checkpoint: '{w.prefix}{prefix}layers.1.norm1.weight' present but the config "
                 "says use_layernorm: False")
        n_layers = 2 + 2 * nb
    else:
        nl = len(dims) - 1
        for i in range(nl):
            w.linear(f"{prefix}moduleList.{i}.linear_1", dims[i + 1], dims[i], body,
                     f"{name}.layers[{i}]")
        norms = []
        if layernorm:
            for i in range(nl - 1):
                nw = w.tensor(f"{prefix}moduleList.{i}.norm_1.weight", (dims[i + 1],))
                nbias = w.tensor(f"{prefix}moduleList.{i}.norm_1.bias", (dims[i + 1],))
                norms.append(f"norm {name}.layer_norms[{i}] {dims[i + 1]} {MLP_LN_EPS!r} {nw} {nbias}")
        elif w.has(f"{prefix}moduleList.0.norm_1.weight"):
            fail(f"checkpoint: '{w.prefix}{prefix}moduleList.0.norm_1.weight' present but the "
                 "config says use_layernorm: False")
        if w.has(f"{prefix}moduleList.{nl - 1}.norm_1.weight"):
            fail(f"checkpoint: '{w.prefix}{prefix}moduleList.{nl - 1}.norm_1.weight': a final "
                 "LayerNorm (use_layernorm_final) is not supported")
        n_layers = nl
    lines.append(f"mlp {name} {act} {1 if residual else 0} {n_layers} {len(norms)}")
    lines.extend(body)
    lines.extend(norms)


def write_actor(cfg, net_key, w, obs_size, chunk, action_dim, lines, name):
    target = cfg.get(f"{net_key}._target_", "model.diffusion.mlp_diffusion.DiffusionMLP")
    if not str(target).endswith("DiffusionMLP") or "Vision" in str(target):
        fail(f"config: '{net_key}._target_' = {target!r} is not supported (only DiffusionMLP)")
    out_act = cfg.get(f"{net_key}.out_activation_type", "Identity")
    if out_act != "Identity":
        fail(f"config: '{net_key}.out_activation_type' = {out_act!r} is not supported (Identity only)")
    d = cfg.num(f"{net_key}.time_dim", 16, kind=int)
    if d < 4 or d % 2:
        fail(f"config: '{net_key}.time_dim' must be even and >= 4, got {d}")
    act = activation(cfg, f"{net_key}.activation_type", "Mish")
    residual = bool(cfg.get(f"{net_key}.residual_style", False))
    layernorm = bool(cfg.get(f"{net_key}.use_layernorm", False))
    mlp_dims = int_list(cfg, f"{net_key}.mlp_dims", required=False) or [256, 256]
    cond_dims = int_list(cfg, f"{net_key}.cond_mlp_dims", required=False)
    cond_dim = cfg.num(f"{net_key}.cond_dim", obs_size, kind=int)
    if cond_dim != obs_size:
        fail(f"config: '{net_key}.cond_dim' = {cond_dim} but obs_dim * cond_steps = {obs_size}")
    for key, want in (("horizon_steps", chunk // max(action_dim, 1)), ("action_dim", action_dim)):
        got = cfg.num(f"{net_key}.{key}", want, kind=int)
        if got != want:
            fail(f"config: '{net_key}.{key}' = {got} differs from the model's {want}")
    lines.append(f"dmlp {name} {d}")
    w.linear("time_embedding.1", 2 * d, d, lines, f"{name}.time_fc1")
    w.linear("time_embedding.3", d, 2 * d, lines, f"{name}.time_fc2")
    cond_width = obs_size
    if cond_dims:
        # DPPO builds cond_mlp as MLP([cond_dim] + cond_mlp_dims), no LayerNorm.
        write_mlp(w, "cond_mlp.", [obs_size] + cond_dims, act, False, False, lines, f"{name}.cond_mlp")
        cond_width = cond_dims[-1]
    elif w.has("cond_mlp.moduleList.0.linear_1.weight"):
        fail(f"checkpoint: '{w.prefix}cond_mlp.moduleList.0.linear_1.weight' present but the "
             f"config has no '{net_key}.cond_mlp_dims'")
    dims = [chunk + d + cond_width] + mlp_dims + [chunk]
    write_mlp(w, "mlp_mean.", dims, act, residual, layernorm, lines, f"{name}.mlp")
    w.check_all_used()


def task_name(cfg):
    """metadata.task_name: the config's env_name, else env, else "dppo". Only a label, so an
    interpolation this tool cannot resolve (e.g. ${oc.env:...}) is not an error here."""
    for key in ("env_name", "env"):
        try:
            v = cfg.get(key)
        except ImportError_:
            continue
        if isinstance(v, str) and v and "${" not in v and "\n" not in v:
            return v
    return "dppo"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--config", required=True)
    ap.add_argument("--normalization", required=True)
    ap.add_argument("--out", required=True, help="output directory (model.txt, weights.bin)")
    ap.add_argument("--weights", choices=["auto", "ema", "model"], default="auto",
                    help="pre-training state dict to use (auto: ema when present, as DPPO)")
    ap.add_argument("--act-steps", type=int, default=None)
    ap.add_argument("--no-critic", action="store_true")
    args = ap.parse_args()
    try:
        lines, blob = convert(args)
    except ImportError_ as e:
        print(f"import-dppo: {e}", file=sys.stderr)
        return 1
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "weights.bin"), "wb") as f:
        for p in blob.parts:
            f.write(p.tobytes())
    with open(os.path.join(args.out, "model.txt"), "w") as f:
        f.write("\n".join(lines) + "\nend\n")
    return 0


def convert(args):
    try:
        import yaml
    except ImportError:
        fail("python3-yaml is needed to read the Hydra config (apt-get install python3-yaml)")
    try:
        import torch
    except ImportError:
        fail("python3-torch is needed to read DPPO checkpoints (apt-get install python3-torch)")
    try:
        with open(args.config) as f:
            root = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as e:
        fail(f"config: cannot read {args.config}: {e}")
    if not isinstance(root, dict):
        fail(f"config: {args.config} is not a YAML mapping")
    cfg = Config(root)
    if cfg.get("model") is None:
        fail("config: missing key 'model'")

    try:
        ck = torch.load(args.checkpoint, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many types (zip, pickle, unsupported global)
        fail(f"checkpoint: cannot read {args.checkpoint}: {e}")
    if not isinstance(ck, dict):
        fail(f"checkpoint: {args.checkpoint} is not a dict (DPPO saves {{'model': ..., 'ema': ...}})")
    finetuned = "model" in ck and isinstance(ck["model"], dict) and any(
        k.startswith("actor_ft.") for k in ck["model"])
    if finetuned:
        sd, source = ck["model"], f"DPPO fine-tuned checkpoint (itr {ck.get('itr', '?')})"
    else:
        which = args.weights
        if which == "auto":
            which = "ema" if "ema" in ck else "model"
        if which not in ck:
            fail(f"checkpoint: missing key '{which}' (the pre-training state dict)")
        sd = ck[which]
        source = f"DPPO pre-training checkpoint (epoch {ck.get('epoch', '?')}, '{which}' weights)"
    if not isinstance(sd, dict):
        fail("checkpoint: the state dict is not a dict of tensors")
    for k, v in sd.items():
        if not torch.is_tensor(v):
            fail(f"checkpoint: '{k}' is not a tensor")

    # DDPM and sizes.
    if cfg.get("model.use_ddim", False):
        fail("config: 'model.use_ddim' = True: DDIM sampling is not supported (DDPM only)")
    if not cfg.get("model.predict_epsilon", True):
        fail("config: 'model.predict_epsilon' = False is not supported (epsilon prediction only)")
    obs_dim = cfg.num("model.obs_dim", cfg.get("obs_dim"), required=True, kind=int)
    action_dim = cfg.num("model.action_dim", cfg.get("action_dim"), required=True, kind=int)
    horizon = cfg.num("model.horizon_steps", cfg.get("horizon_steps"), required=True, kind=int)
    cond_steps = cfg.num("cond_steps", 1, kind=int)
    act_steps = args.act_steps or cfg.num("act_steps", horizon, kind=int)
    K = cfg.num("model.denoising_steps", 100, kind=int)
    K_ft = cfg.num("model.ft_denoising_steps", 0, kind=int) if finetuned else 0
    if finetuned and cfg.get("model.ft_denoising_steps") is None:
        fail("config: missing key 'model.ft_denoising_steps' (needed for a fine-tuned checkpoint)")
    if not 0 <= K_ft <= K:
        fail(f"config: 'model.ft_denoising_steps' = {K_ft} must be in [0, {K}]")
    dclip = cfg.num("model.denoised_clip_value", 1.0)
    if dclip is None:
        fail("config: 'model.denoised_clip_value' = null (no x0 clip) is not supported")
    rclip = cfg.num("model.randn_clip_value", 10.0)
    fclip = cfg.num("model.final_action_clip_value", None)
    min_std = cfg.num("model.min_sampling_denoising_std", 0.1)
    min_lp = cfg.num("model.min_logprob_denoising_std", 0.1)
    obs_size, chunk = obs_dim * cond_steps, horizon * action_dim

    blob = Blob()
    lines = ["dia-dppo 1", f"source {source}",
             f"task {task_name(cfg)}",
             f"dims {obs_dim} {action_dim} {horizon} {act_steps} {cond_steps}",
             f"ddpm {K} {K_ft} {dclip!r} {rclip!r} {'none' if fclip is None else repr(fclip)} "
             f"{min_std!r} {min_lp!r}",
             "obs_scaling dppo"]
    for name, arr in zip(("betas", "alphas_cumprod", "alphas_cumprod_prev"), dppo_schedule(torch, K)):
        lines.append(f"array ddpm.{name} {K} {blob.add(arr.astype(np.float32))}")

    try:
        norm = np.load(args.normalization)
    except Exception as e:
        fail(f"normalization: cannot read {args.normalization}: {e}")
    for key, width in (("obs_min", obs_dim), ("obs_max", obs_dim), ("action_min", action_dim),
                       ("action_max", action_dim)):
        if key not in norm:
            fail(f"normalization: missing key '{key}' in {args.normalization}")
        a = np.asarray(norm[key], dtype=np.float64).ravel()
        if a.size != width:
            fail(f"normalization: '{key}' has {a.size} values, expected {width}")
        if not np.all(np.isfinite(a)):
            fail(f"normalization: '{key}' holds NaN or Inf")
        lines.append(f"array normalization.{key} {width} {blob.add(a.astype(np.float32))}")

    if finetuned:
        net_key = "model.actor"
        if cfg.get(net_key) is None:
            fail("config: missing key 'model.actor' (the fine-tuned run's network)")
        write_actor(cfg, net_key, Weights(sd, "actor.", blob), obs_size, chunk, action_dim, lines, "actor_pretrained")
        write_actor(cfg, net_key, Weights(sd, "actor_ft.", blob), obs_size, chunk, action_dim, lines, "actor_finetuned")
        if not args.no_critic and any(k.startswith("critic.") for k in sd):
            ck_key = "model.critic"
            target = str(cfg.get(f"{ck_key}._target_", "CriticObs"))
            if not target.endswith("CriticObs"):
                fail(f"config: '{ck_key}._target_' = {target!r}: only CriticObs (V(s)) is imported "
                     "(pass --no-critic to skip it)")
            dims = [obs_size] + (int_list(cfg, f"{ck_key}.mlp_dims") or []) + [1]
            qw = Weights(sd, "critic.Q1.", blob)
            write_mlp(qw, "", dims,
                      activation(cfg, f"{ck_key}.activation_type", "Mish"),
                      bool(cfg.get(f"{ck_key}.residual_style", False)),
                      bool(cfg.get(f"{ck_key}.use_layernorm", False)), lines, "critics.value")
            qw.check_all_used()
            cw = Weights(sd, "critic.", blob)
            cw.used = {k for k in sd if k.startswith("critic.Q1.")}
            cw.check_all_used()
    else:
        net_key = "model.network"
        if cfg.get(net_key) is None:
            net_key = "model.actor" if cfg.get("model.actor") is not None else None
        if net_key is None:
            fail("config: missing key 'model.network' (the pre-training run's network)")
        for name in ("actor_pretrained", "actor_finetuned"):
            write_actor(cfg, net_key, Weights(sd, "network.", blob), obs_size, chunk, action_dim, lines, name)
    return lines, blob


if __name__ == "__main__":
    sys.exit(main())
