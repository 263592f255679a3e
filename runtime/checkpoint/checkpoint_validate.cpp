// The semantic checks of a model (docs/CHECKPOINT.md): shapes agree, values finite and
// bounded, sizes within Limits. Every message names the field path and both sizes.
#include <cmath>
#include <string>
#include <vector>

#include "runtime/bf16.h"
#include "runtime/checkpoint/checkpoint_internal.h"

namespace dia::checkpoint {
using namespace internal;
namespace {

bool check_int(int64_t v, int64_t lo, int64_t hi, const std::string& field, Err e) {
  if (v < lo || v > hi)
    return fail(e, field,
                "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
                    std::to_string(v));
  return true;
}

bool check_len(size_t got, uint64_t want, const std::string& field, Err e) {
  if (got != want)
    return fail(e, field,
                "expected " + std::to_string(want) + " floats, got " + std::to_string(got));
  return true;
}

// Finite and within Limits::kMaxMagnitude (the load half of the non-finite guard).
bool check_magnitude(float v, const std::string& field, Err e) {
  if (!std::isfinite(v)) return fail(e, field, "not finite (" + fmt(v) + ")");
  if (std::fabs(v) > Limits::kMaxMagnitude)
    return fail(e, field,
                "magnitude " + fmt(v) + " exceeds " + fmt(Limits::kMaxMagnitude) +
                    " (float32 overflow risk; docs/RELIABILITY.md)");
  return true;
}

bool check_finite(const std::vector<float>& v, const std::string& field, Err e) {
  for (size_t i = 0; i < v.size(); ++i)
    if (!check_magnitude(v[i], at(field, i), e)) return false;
  return true;
}

bool check_floats(const std::vector<float>& v, uint64_t want, const std::string& field,
                  Budget& budget, Err e) {
  return check_len(v.size(), want, field, e) && budget.add(want, field, e) &&
         check_finite(v, field, e);
}

bool check_linear_data(const LinearWeights& l, const std::string& p, Budget& budget, Err e) {
  const uint64_t n = static_cast<uint64_t>(l.in) * static_cast<uint64_t>(l.out);
  const std::string wf = p + (l.bf16 ? ".weight_bf16" : ".weight");
  if (!check_floats(l.weight, n, wf, budget, e) ||
      !check_floats(l.bias, static_cast<uint64_t>(l.out), p + ".bias", budget, e))
    return false;
  if (l.bf16)
    for (size_t i = 0; i < l.weight.size(); ++i)
      if (!is_bf16_exact(l.weight[i]))
        return fail(e, at(wf, i),
                    fmt(l.weight[i]) + " is not a bf16 value (round with convert_to_bf16)");
  return true;
}

// A Linear whose shape is fixed (the time-embedding layers).
bool check_linear(const LinearWeights& l, int32_t in, int32_t out, const std::string& p,
                  Budget& budget, Err e) {
  if (l.in != in)
    return fail(e, p + ".in", "expected " + std::to_string(in) + ", got " + std::to_string(l.in));
  if (l.out != out)
    return fail(e, p + ".out",
                "expected " + std::to_string(out) + ", got " + std::to_string(l.out));
  return check_linear_data(l, p, budget, e);
}

bool check_activation(Activation a, const std::string& field, Err e) {
  const auto v = static_cast<unsigned>(a);
  if (v > static_cast<unsigned>(kLastActivation))
    return fail(e, field, "unknown activation " + std::to_string(v));
  return true;
}

// DPPO's use_layernorm (model.h): one LayerNorm of width `width` per slot.
bool check_layer_norm(const LayerNormWeights& ln, int32_t width, const std::string& p,
                      Budget& budget, Err e) {
  if (!check_floats(ln.weight, static_cast<uint64_t>(width), p + ".weight", budget, e) ||
      !check_floats(ln.bias, static_cast<uint64_t>(width), p + ".bias", budget, e))
    return false;
  if (!std::isfinite(ln.eps) || !(ln.eps > 0.0f) || !(ln.eps <= 1.0f))
    return fail(e, p + ".eps", "must be in (0, 1], got " + fmt(ln.eps));
  return true;
}

// The layer chain of DPPO's MLP / ResidualMLP from `in` to `out` (SPEC 2, model.h).
bool check_mlp(const MlpWeights& m, int32_t in, int32_t out, const std::string& p, Budget& budget,
               Err e) {
  if (!check_activation(m.activation, p + ".activation", e)) return false;
  const size_t n = m.layers.size();
  if (n == 0) return fail(e, p + ".layers", "empty");
  if (n > static_cast<size_t>(Limits::kMaxLayers))
    return fail(
        e, p + ".layers",
        "at most " + std::to_string(Limits::kMaxLayers) + " layers, got " + std::to_string(n));
  // ResidualMLP: Linear(in, h), (len(mlp_dims)-1)/2 blocks of two h x h, Linear(h, out):
  // an even number of layers >= 2 (len(mlp_dims) odd >= 1).
  if (m.residual_style && (n < 2 || n % 2 != 0))
    return fail(e, p + ".layers",
                "residual_style needs Linear(in,h), pairs of h x h, Linear(h,out): an even "
                "number of layers >= 2, got " +
                    std::to_string(n));
  for (size_t i = 0; i < n; ++i) {
    const LinearWeights& l = m.layers[i];
    const std::string lp = at(p + ".layers", i);
    if (i == 0) {
      if (l.in != in)
        return fail(e, lp + ".in",
                    "expected input width " + std::to_string(in) + ", got " + std::to_string(l.in));
    } else if (l.in != m.layers[i - 1].out) {
      return fail(e, lp + ".in",
                  "expected " + std::to_string(m.layers[i - 1].out) + " (= layers[" +
                      std::to_string(i - 1) + "].out), got " + std::to_string(l.in));
    }
    if (i + 1 == n) {
      if (l.out != out)
        return fail(
            e, lp + ".out",
            "expected output width " + std::to_string(out) + ", got " + std::to_string(l.out));
    } else {
      if (!check_int(l.out, 1, Limits::kMaxHiddenWidth, lp + ".out", e)) return false;
      if (m.residual_style && i >= 1 && l.out != l.in)
        return fail(e, lp + ".out",
                    "residual blocks are h x h with h = " + std::to_string(l.in) + ", got " +
                        std::to_string(l.out));
    }
    if (!check_linear_data(l, lp, budget, e)) return false;
  }
  // layer_norms: empty, or 2 per residual block / 1 per hidden layer (model.h).
  const size_t nn = m.layer_norms.size();
  if (nn != 0) {
    const size_t want = m.residual_style ? n - 2 : n - 1;
    if (nn != want)
      return fail(e, p + ".layer_norms",
                  std::string("expected 0 or ") + std::to_string(want) +
                      (m.residual_style ? " (2 per residual block)" : " (1 per hidden layer)") +
                      ", got " + std::to_string(nn));
    for (size_t i = 0; i < nn; ++i) {
      // Residual: every norm is of the hidden width; MLP: of hidden layer i's output.
      const int32_t width = m.residual_style ? m.layers[0].out : m.layers[i].out;
      if (!check_layer_norm(m.layer_norms[i], width, at(p + ".layer_norms", i), budget, e))
        return false;
    }
  }
  return true;
}

// DiffusionMLP: time MLP time_dim -> 2 time_dim -> time_dim, then the MLP whose input
// width is `chunk` + time_dim + (`cond` or, with a cond_mlp, its output width). Only an
// actor may have a cond_mlp (allow_cond_mlp).
bool check_diffusion_mlp(const DiffusionMlpWeights& d, int32_t chunk, int32_t cond, int32_t out,
                         bool allow_cond_mlp, const std::string& p, Budget& budget, Err e) {
  // half - 1 divides in the sinusoid's frequencies (SPEC 2), so half >= 2.
  if (!check_int(d.time_dim, 4, Limits::kMaxTimeDim, p + ".time_dim", e)) return false;
  if (d.time_dim % 2 != 0)
    return fail(e, p + ".time_dim", "must be even, got " + std::to_string(d.time_dim));
  int32_t cond_width = cond;
  if (d.cond_mlp) {
    if (!allow_cond_mlp) return fail(e, p + ".cond_mlp", "only an actor may have one");
    const MlpWeights& c = *d.cond_mlp;
    if (c.residual_style)
      return fail(e, p + ".cond_mlp.residual_style", "must be false (DPPO's MLP)");
    if (c.layers.empty()) return fail(e, p + ".cond_mlp.layers", "empty");
    const int32_t cw = c.layers.back().out;
    if (!check_int(cw, 1, Limits::kMaxHiddenWidth,
                   at(p + ".cond_mlp.layers", c.layers.size() - 1) + ".out", e) ||
        !check_mlp(c, cond, cw, p + ".cond_mlp", budget, e))
      return false;
    cond_width = cw;
  }
  return check_linear(d.time_fc1, d.time_dim, 2 * d.time_dim, p + ".time_fc1", budget, e) &&
         check_linear(d.time_fc2, 2 * d.time_dim, d.time_dim, p + ".time_fc2", budget, e) &&
         check_mlp(d.mlp, chunk + d.time_dim + cond_width, out, p + ".mlp", budget, e);
}

bool same_mlp_shape(const MlpWeights& a, const MlpWeights& b, const std::string& p, Err e) {
  if (a.activation != b.activation) return fail(e, p + ".activation", "differs");
  if (a.residual_style != b.residual_style) return fail(e, p + ".residual_style", "differs");
  if (a.layers.size() != b.layers.size())
    return fail(e, p + ".layers",
                std::to_string(b.layers.size()) + " layers vs " + std::to_string(a.layers.size()));
  for (size_t i = 0; i < a.layers.size(); ++i)
    if (a.layers[i].in != b.layers[i].in || a.layers[i].out != b.layers[i].out)
      return fail(e, at(p + ".layers", i),
                  std::to_string(b.layers[i].out) + "x" + std::to_string(b.layers[i].in) + " vs " +
                      std::to_string(a.layers[i].out) + "x" + std::to_string(a.layers[i].in));
  if (a.layer_norms.size() != b.layer_norms.size())
    return fail(
        e, p + ".layer_norms",
        std::to_string(b.layer_norms.size()) + " vs " + std::to_string(a.layer_norms.size()));
  return true;
}

bool check_normalization(const std::vector<float>& lo, const std::vector<float>& hi, int32_t dim,
                         const std::string& lo_name, const std::string& hi_name, Budget& budget,
                         Err e) {
  if (!check_floats(lo, static_cast<uint64_t>(dim), lo_name, budget, e) ||
      !check_floats(hi, static_cast<uint64_t>(dim), hi_name, budget, e))
    return false;
  for (size_t i = 0; i < lo.size(); ++i)
    if (!(lo[i] <= hi[i]))
      return fail(e, at(lo_name, i),
                  "min " + fmt(lo[i]) + " > max " + fmt(hi[i]) + " (" + at(hi_name, i) + ")");
  return true;
}

bool check_open_unit(const std::vector<float>& v, bool include_one, const std::string& field,
                     Err e) {
  for (size_t i = 0; i < v.size(); ++i) {
    const float x = v[i];
    if (!(x > 0.0f) || (include_one ? !(x <= 1.0f) : !(x < 1.0f)))
      return fail(e, at(field, i),
                  std::string("must be in (0, 1") + (include_one ? "]" : ")") + ", got " + fmt(x));
  }
  return true;
}

bool check_positive(float v, const std::string& field, Err e) {
  if (!std::isfinite(v) || !(v > 0.0f))
    return fail(e, field, "must be finite and > 0, got " + fmt(v));
  return check_magnitude(v, field, e);
}

bool check_nonnegative(float v, const std::string& field, Err e) {
  if (!std::isfinite(v) || !(v >= 0.0f))
    return fail(e, field, "must be finite and >= 0, got " + fmt(v));
  return check_magnitude(v, field, e);
}

}  // namespace

bool validate(const PolicyModel& m, std::string* error) {
  Err e = error;
  Budget budget;
  // Metadata: only bounded, any bytes allowed.
  if (m.metadata.task_name.size() > Limits::kMaxTextBytes)
    return fail(e, "metadata.task_name", "longer than " + std::to_string(Limits::kMaxTextBytes));
  if (m.metadata.config_text.size() > Limits::kMaxTextBytes)
    return fail(e, "metadata.config_text", "longer than " + std::to_string(Limits::kMaxTextBytes));
  if (m.metadata.creator.size() > Limits::kMaxTextBytes)
    return fail(e, "metadata.creator", "longer than " + std::to_string(Limits::kMaxTextBytes));

  // Dimensions.
  const Dimensions& d = m.dims;
  if (!check_int(d.obs_dim, 1, Limits::kMaxObsDim, "dimensions.obs_dim", e) ||
      !check_int(d.action_dim, 1, Limits::kMaxActionDim, "dimensions.action_dim", e) ||
      !check_int(d.horizon_steps, 1, Limits::kMaxHorizonSteps, "dimensions.horizon_steps", e) ||
      !check_int(d.act_steps, 1, d.horizon_steps, "dimensions.act_steps", e) ||
      !check_int(d.cond_steps, 1, Limits::kMaxCondSteps, "dimensions.cond_steps", e))
    return false;
  const int64_t chunk64 = int64_t{d.horizon_steps} * d.action_dim;
  const int64_t obs64 = int64_t{d.cond_steps} * d.obs_dim;
  if (!check_int(chunk64, 1, Limits::kMaxChunkFloats, "dimensions.horizon_steps*action_dim", e) ||
      !check_int(obs64, 1, Limits::kMaxObsFloats, "dimensions.cond_steps*obs_dim", e))
    return false;
  const auto chunk = static_cast<int32_t>(chunk64);
  const auto obs = static_cast<int32_t>(obs64);

  // Normalisation, per raw dimension (not per history step).
  const Normalization& n = m.normalization;
  if (!check_normalization(n.obs_min, n.obs_max, d.obs_dim, "normalization.obs_min",
                           "normalization.obs_max", budget, e) ||
      !check_normalization(n.action_min, n.action_max, d.action_dim, "normalization.action_min",
                           "normalization.action_max", budget, e))
    return false;

  // DDPM.
  const DdpmConstants& q = m.ddpm;
  if (!check_int(q.denoising_steps, 1, Limits::kMaxDenoisingSteps, "ddpm.denoising_steps", e) ||
      !check_int(q.ft_denoising_steps, 0, q.denoising_steps, "ddpm.ft_denoising_steps", e))
    return false;
  const auto K = static_cast<uint64_t>(q.denoising_steps);
  if (!check_floats(q.betas, K, "ddpm.betas", budget, e) ||
      !check_floats(q.alphas_cumprod, K, "ddpm.alphas_cumprod", budget, e) ||
      !check_floats(q.alphas_cumprod_prev, K, "ddpm.alphas_cumprod_prev", budget, e))
    return false;
  // The step formulas divide by abar_t and by 1 - abar_t (SPEC 3), so abar_t in (0, 1).
  if (!check_open_unit(q.betas, false, "ddpm.betas", e) ||
      !check_open_unit(q.alphas_cumprod, false, "ddpm.alphas_cumprod", e) ||
      !check_open_unit(q.alphas_cumprod_prev, true, "ddpm.alphas_cumprod_prev", e))
    return false;
  if (!check_positive(q.denoised_clip_value, "ddpm.denoised_clip_value", e) ||
      !check_positive(q.randn_clip_value, "ddpm.randn_clip_value", e) ||
      (q.final_action_clip_value &&
       !check_positive(*q.final_action_clip_value, "ddpm.final_action_clip_value", e)) ||
      !check_nonnegative(q.min_sampling_denoising_std, "ddpm.min_sampling_denoising_std", e) ||
      !check_nonnegative(q.min_logprob_denoising_std, "ddpm.min_logprob_denoising_std", e))
    return false;

  if (static_cast<unsigned>(n.obs_scaling) > static_cast<unsigned>(ObsScaling::kDppoEpsilon))
    return fail(e, "normalization.obs_scaling",
                "unknown value " + std::to_string(static_cast<unsigned>(n.obs_scaling)));

  // Actors: concat(x (Ta*Da), temb, obs (To*Do) or cond_mlp(obs)) -> eps (Ta*Da).
  if (!check_diffusion_mlp(m.actor_pretrained, chunk, obs, chunk, true, "actor_pretrained", budget,
                           e) ||
      !check_diffusion_mlp(m.actor_finetuned, chunk, obs, chunk, true, "actor_finetuned", budget,
                           e))
    return false;
  if (m.actor_pretrained.cond_mlp.has_value() != m.actor_finetuned.cond_mlp.has_value())
    return fail(e, "actor_finetuned.cond_mlp",
                "present in one actor only (actor_finetuned must have actor_pretrained's shape)");
  if (!check_bf16_placement(m, e)) return false;
  if (m.actor_pretrained.cond_mlp &&
      !same_mlp_shape(*m.actor_pretrained.cond_mlp, *m.actor_finetuned.cond_mlp,
                      "actor_finetuned.cond_mlp", e))
    return false;
  if (m.actor_finetuned.time_dim != m.actor_pretrained.time_dim)
    return fail(e, "actor_finetuned.time_dim", "differs from actor_pretrained.time_dim");
  if (!same_mlp_shape(m.actor_pretrained.mlp, m.actor_finetuned.mlp, "actor_finetuned.mlp", e)) {
    if (e) *e += " (actor_finetuned must have actor_pretrained's shape)";
    return false;
  }

  // Critics.
  if (m.critics) {
    const CriticWeights& c = *m.critics;
    if (c.value && !check_mlp(*c.value, obs, 1, "critics.value", budget, e)) return false;
    if (c.q_heads.size() > static_cast<size_t>(Limits::kMaxQHeads))
      return fail(e, "critics.q_heads",
                  "at most " + std::to_string(Limits::kMaxQHeads) + ", got " +
                      std::to_string(c.q_heads.size()));
    for (size_t i = 0; i < c.q_heads.size(); ++i)
      if (!check_mlp(c.q_heads[i], obs + chunk, 1, at("critics.q_heads", i), budget, e))
        return false;
    if (!c.q_target_heads.empty() && c.q_target_heads.size() != c.q_heads.size())
      return fail(e, "critics.q_target_heads",
                  "expected 0 or " + std::to_string(c.q_heads.size()) + " (as q_heads), got " +
                      std::to_string(c.q_target_heads.size()));
    for (size_t i = 0; i < c.q_target_heads.size(); ++i) {
      const std::string p = at("critics.q_target_heads", i);
      if (!check_mlp(c.q_target_heads[i], obs + chunk, 1, p, budget, e) ||
          !same_mlp_shape(c.q_heads[i], c.q_target_heads[i], p, e))
        return false;
    }
    // V_k: concat(obs, x_k, temb(k)) -> 1 (model.h).
    if (c.inner_value && !check_diffusion_mlp(*c.inner_value, obs + chunk, 0, 1, false,
                                              "critics.inner_value", budget, e))
      return false;
  }
  return true;
}

}  // namespace dia::checkpoint
