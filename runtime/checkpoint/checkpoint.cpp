#include "runtime/checkpoint/checkpoint.h"

#include <fcntl.h>
#include <flatbuffers/flatbuffers.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <new>
#include <stdexcept>

#include "dia_checkpoint_generated.h"

// Float vectors are copied with memcpy, which is only the wire format on little-endian hosts.
static_assert(FLATBUFFERS_LITTLEENDIAN, "dia checkpoints assume a little-endian host");

namespace dia::checkpoint {
namespace {

namespace fb = ::dia_fb;
using Err = std::string*;

// ---- messages -------------------------------------------------------------------------

bool fail(Err e, const std::string& field, const std::string& what) {
  if (e) *e = field.empty() ? what : field + ": " + what;
  return false;
}

std::string at(const std::string& base, size_t i) { return base + "[" + std::to_string(i) + "]"; }

std::string fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

// ---- semantic checks ------------------------------------------------------------------

// Running total of floats over the whole model, so the sum of individually bounded parts
// is bounded too.
struct Budget {
  uint64_t floats = 0;
  uint64_t limit = Limits::kMaxTotalFloats;
  bool add(uint64_t n, const std::string& field, Err e) {
    floats += n;
    if (floats > limit)
      return fail(e, field, "model exceeds " + std::to_string(limit) + " floats in total");
    return true;
  }
};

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
  return check_floats(l.weight, n, p + ".weight", budget, e) &&
         check_floats(l.bias, static_cast<uint64_t>(l.out), p + ".bias", budget, e);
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

bool validate_impl(const PolicyModel& m, Err e) {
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

// ---- writing --------------------------------------------------------------------------

using Fbb = flatbuffers::FlatBufferBuilder;

flatbuffers::Offset<flatbuffers::Vector<float>> floats(Fbb& fbb, const std::vector<float>& v) {
  // The schema's force_align: 32 (FlatBuffers 2.0.8 asserts alignment <= 32 in debug builds).
  fbb.ForceVectorAlignment(v.size(), sizeof(float), 32);
  return fbb.CreateVector(v);
}

flatbuffers::Offset<fb::Linear> write_linear(Fbb& fbb, const LinearWeights& l) {
  const auto w = floats(fbb, l.weight);
  const auto b = floats(fbb, l.bias);
  return fb::CreateLinear(fbb, l.in, l.out, w, b);
}

flatbuffers::Offset<fb::Mlp> write_mlp(Fbb& fbb, const MlpWeights& m) {
  std::vector<flatbuffers::Offset<fb::Linear>> layers;
  layers.reserve(m.layers.size());
  for (const LinearWeights& l : m.layers) layers.push_back(write_linear(fbb, l));
  const auto lv = fbb.CreateVector(layers);
  // Absent when there are none, so a model without them has no trace of the field.
  flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<fb::LayerNorm>>> nv = 0;
  if (!m.layer_norms.empty()) {
    std::vector<flatbuffers::Offset<fb::LayerNorm>> norms;
    norms.reserve(m.layer_norms.size());
    for (const LayerNormWeights& ln : m.layer_norms) {
      const auto w = floats(fbb, ln.weight);
      const auto b = floats(fbb, ln.bias);
      norms.push_back(fb::CreateLayerNorm(fbb, w, b, ln.eps));
    }
    nv = fbb.CreateVector(norms);
  }
  return fb::CreateMlp(fbb, static_cast<fb::Activation>(m.activation), m.residual_style, lv, nv);
}

flatbuffers::Offset<fb::DiffusionMlp> write_diffusion_mlp(Fbb& fbb, const DiffusionMlpWeights& d) {
  const auto t1 = write_linear(fbb, d.time_fc1);
  const auto t2 = write_linear(fbb, d.time_fc2);
  const auto mlp = write_mlp(fbb, d.mlp);
  const flatbuffers::Offset<fb::Mlp> cond = d.cond_mlp ? write_mlp(fbb, *d.cond_mlp) : 0;
  return fb::CreateDiffusionMlp(fbb, d.time_dim, t1, t2, mlp, cond);
}

flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<fb::Mlp>>> write_mlps(
    Fbb& fbb, const std::vector<MlpWeights>& v) {
  std::vector<flatbuffers::Offset<fb::Mlp>> heads;
  heads.reserve(v.size());
  for (const MlpWeights& m : v) heads.push_back(write_mlp(fbb, m));
  return fbb.CreateVector(heads);
}

uint64_t mlp_floats(const MlpWeights& m) {
  uint64_t n = 0;
  for (const LinearWeights& l : m.layers) n += l.weight.size() + l.bias.size();
  for (const LayerNormWeights& l : m.layer_norms) n += l.weight.size() + l.bias.size();
  return n;
}

uint64_t dmlp_floats(const DiffusionMlpWeights& d) {
  return d.time_fc1.weight.size() + d.time_fc1.bias.size() + d.time_fc2.weight.size() +
         d.time_fc2.bias.size() + mlp_floats(d.mlp) + (d.cond_mlp ? mlp_floats(*d.cond_mlp) : 0);
}

// ---- reading --------------------------------------------------------------------------

// Decoding copies every float vector. The Verifier bounds each vector by the buffer size,
// but tables may share vectors (a DAG), so the copies are budgeted too: a small hostile
// file must not expand into gigabytes.
struct Decoder {
  Budget budget;
  std::string* error;
  LoadStatus status = LoadStatus::kBadCheckpoint;

  bool copy(const flatbuffers::Vector<float>* v, std::vector<float>& out,
            const std::string& field) {
    if (!v) {
      out.clear();
      return true;  // absent = empty; validate() reports the length
    }
    if (!budget.add(v->size(), field, error)) return false;
    out.resize(v->size());
    if (v->size()) std::memcpy(out.data(), v->data(), v->size() * sizeof(float));
    return true;
  }

  bool string(const flatbuffers::String* s, std::string& out, const std::string& field) {
    out.clear();
    if (!s) return true;
    if (s->size() > Limits::kMaxTextBytes)
      return fail(error, field, "longer than " + std::to_string(Limits::kMaxTextBytes));
    out.assign(s->c_str(), s->size());
    return true;
  }

  bool activation(fb::Activation a, Activation& out, const std::string& field) {
    const auto v = static_cast<unsigned>(a);
    if (v > static_cast<unsigned>(fb::Activation::MAX)) {
      status = LoadStatus::kUnsupported;
      return fail(error, field,
                  "unknown activation " + std::to_string(v) + " (written by a newer dia?)");
    }
    out = static_cast<Activation>(v);
    return true;
  }

  bool linear(const fb::Linear* l, LinearWeights& out, const std::string& p) {
    if (!l) return fail(error, p, "missing");
    out.in = l->in_features();
    out.out = l->out_features();
    return copy(l->weight(), out.weight, p + ".weight") && copy(l->bias(), out.bias, p + ".bias");
  }

  bool mlp(const fb::Mlp* m, MlpWeights& out, const std::string& p) {
    if (!m) return fail(error, p, "missing");
    if (!activation(m->activation(), out.activation, p + ".activation")) return false;
    out.residual_style = m->residual_style();
    out.layers.clear();
    const auto* layers = m->layers();
    if (!layers) return fail(error, p + ".layers", "missing");
    if (layers->size() > static_cast<flatbuffers::uoffset_t>(Limits::kMaxLayers))
      return fail(error, p + ".layers",
                  "at most " + std::to_string(Limits::kMaxLayers) + " layers, got " +
                      std::to_string(layers->size()));
    out.layers.resize(layers->size());
    for (flatbuffers::uoffset_t i = 0; i < layers->size(); ++i)
      if (!linear(layers->Get(i), out.layers[i], at(p + ".layers", i))) return false;
    out.layer_norms.clear();
    if (const auto* norms = m->layer_norms()) {
      // validate() checks the count against the layers; this only bounds the allocation.
      if (norms->size() > static_cast<flatbuffers::uoffset_t>(Limits::kMaxLayers))
        return fail(error, p + ".layer_norms",
                    "at most " + std::to_string(Limits::kMaxLayers) + ", got " +
                        std::to_string(norms->size()));
      out.layer_norms.resize(norms->size());
      for (flatbuffers::uoffset_t i = 0; i < norms->size(); ++i) {
        const fb::LayerNorm* ln = norms->Get(i);
        const std::string np = at(p + ".layer_norms", i);
        if (!ln) return fail(error, np, "missing");
        out.layer_norms[i].eps = ln->eps();
        if (!copy(ln->weight(), out.layer_norms[i].weight, np + ".weight") ||
            !copy(ln->bias(), out.layer_norms[i].bias, np + ".bias"))
          return false;
      }
    }
    return true;
  }

  bool mlps(const flatbuffers::Vector<flatbuffers::Offset<fb::Mlp>>* v,
            std::vector<MlpWeights>& out, const std::string& p) {
    out.clear();
    if (!v) return true;
    if (v->size() > static_cast<flatbuffers::uoffset_t>(Limits::kMaxQHeads))
      return fail(
          error, p,
          "at most " + std::to_string(Limits::kMaxQHeads) + ", got " + std::to_string(v->size()));
    out.resize(v->size());
    for (flatbuffers::uoffset_t i = 0; i < v->size(); ++i)
      if (!mlp(v->Get(i), out[i], at(p, i))) return false;
    return true;
  }

  bool diffusion_mlp(const fb::DiffusionMlp* d, DiffusionMlpWeights& out, const std::string& p) {
    if (!d) return fail(error, p, "missing");
    out.time_dim = d->time_dim();
    out.cond_mlp.reset();
    if (d->cond_mlp() && !mlp(d->cond_mlp(), out.cond_mlp.emplace(), p + ".cond_mlp")) return false;
    return linear(d->time_fc1(), out.time_fc1, p + ".time_fc1") &&
           linear(d->time_fc2(), out.time_fc2, p + ".time_fc2") &&
           mlp(d->mlp(), out.mlp, p + ".mlp");
  }

  bool checkpoint(const fb::Checkpoint* c, PolicyModel& m) {
    m.schema_version = c->schema_version();
    if (m.schema_version == 0)
      return fail(error, "schema_version", "missing or 0 (the first version is 1)");
    if (m.schema_version > kSchemaVersion) {
      status = LoadStatus::kUnsupported;
      return fail(error, "schema_version",
                  std::to_string(m.schema_version) + " is newer than this library's " +
                      std::to_string(kSchemaVersion));
    }
    const fb::Metadata* md = c->metadata();
    if (!md) return fail(error, "metadata", "missing");
    if (!string(md->task_name(), m.metadata.task_name, "metadata.task_name") ||
        !string(md->config_text(), m.metadata.config_text, "metadata.config_text") ||
        !string(md->creator(), m.metadata.creator, "metadata.creator"))
      return false;

    const fb::Dimensions* d = c->dimensions();
    if (!d) return fail(error, "dimensions", "missing");
    m.dims.obs_dim = d->obs_dim();
    m.dims.action_dim = d->action_dim();
    m.dims.horizon_steps = d->horizon_steps();
    m.dims.act_steps = d->act_steps();
    m.dims.cond_steps = d->cond_steps();

    const fb::Normalization* n = c->normalization();
    if (!n) return fail(error, "normalization", "missing");
    if (!copy(n->obs_min(), m.normalization.obs_min, "normalization.obs_min") ||
        !copy(n->obs_max(), m.normalization.obs_max, "normalization.obs_max") ||
        !copy(n->action_min(), m.normalization.action_min, "normalization.action_min") ||
        !copy(n->action_max(), m.normalization.action_max, "normalization.action_max"))
      return false;
    const auto scaling = static_cast<unsigned>(n->obs_scaling());
    if (scaling > static_cast<unsigned>(fb::ObsScaling::MAX)) {
      status = LoadStatus::kUnsupported;
      return fail(error, "normalization.obs_scaling",
                  "unknown value " + std::to_string(scaling) + " (written by a newer dia?)");
    }
    m.normalization.obs_scaling = static_cast<ObsScaling>(scaling);

    const fb::Ddpm* q = c->ddpm();
    if (!q) return fail(error, "ddpm", "missing");
    m.ddpm.denoising_steps = q->denoising_steps();
    m.ddpm.ft_denoising_steps = q->ft_denoising_steps();
    if (!copy(q->betas(), m.ddpm.betas, "ddpm.betas") ||
        !copy(q->alphas_cumprod(), m.ddpm.alphas_cumprod, "ddpm.alphas_cumprod") ||
        !copy(q->alphas_cumprod_prev(), m.ddpm.alphas_cumprod_prev, "ddpm.alphas_cumprod_prev"))
      return false;
    m.ddpm.denoised_clip_value = q->denoised_clip_value();
    m.ddpm.randn_clip_value = q->randn_clip_value();
    const flatbuffers::Optional<float> clip = q->final_action_clip_value();
    if (clip.has_value())
      m.ddpm.final_action_clip_value = *clip;
    else
      m.ddpm.final_action_clip_value.reset();
    m.ddpm.min_sampling_denoising_std = q->min_sampling_denoising_std();
    m.ddpm.min_logprob_denoising_std = q->min_logprob_denoising_std();

    if (!diffusion_mlp(c->actor_pretrained(), m.actor_pretrained, "actor_pretrained") ||
        !diffusion_mlp(c->actor_finetuned(), m.actor_finetuned, "actor_finetuned"))
      return false;

    m.critics.reset();
    if (const fb::Critics* cr = c->critics()) {
      CriticWeights& cw = m.critics.emplace();
      if (cr->value() && !mlp(cr->value(), cw.value.emplace(), "critics.value")) return false;
      if (!mlps(cr->q_heads(), cw.q_heads, "critics.q_heads") ||
          !mlps(cr->q_target_heads(), cw.q_target_heads, "critics.q_target_heads"))
        return false;
      if (cr->inner_value() &&
          !diffusion_mlp(cr->inner_value(), cw.inner_value.emplace(), "critics.inner_value"))
        return false;
    }
    return true;
  }
};

std::string escape4(const uint8_t* p) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const unsigned char ch = p[i];
    if (ch >= 0x20 && ch < 0x7f) {
      s += static_cast<char>(ch);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", ch);
      s += buf;
    }
  }
  return s;
}

// Byte offset of Checkpoint.checksum in a verified buffer, or 0 if the field is absent
// (offset 0 is the root offset, never a field).
size_t checksum_offset(const uint8_t* buf) {
  const auto* root = flatbuffers::GetRoot<flatbuffers::Table>(buf);
  const uint8_t* p = root->GetAddressOf(fb::Checkpoint::VT_CHECKSUM);
  return p ? static_cast<size_t>(p - buf) : 0;
}

// CRC of the buffer with the 4 checksum bytes read as zero.
uint32_t buffer_crc(const uint8_t* buf, size_t size, size_t off) {
  const uint8_t zeros[4] = {0, 0, 0, 0};
  uint32_t crc = detail::crc32(buf, off);
  crc = detail::crc32(zeros, 4, crc);
  return detail::crc32(buf + off + 4, size - off - 4, crc);
}

bool verify_structure(const uint8_t* buf, size_t size) {
  // Bounds, offsets, alignment, nesting depth and table count of every object reachable
  // from the root; after this, reading through the generated accessors is memory safe.
  flatbuffers::Verifier verifier(buf, size, /*max_depth=*/64, /*max_tables=*/1000000,
                                 /*check_alignment=*/true);
  return fb::VerifyCheckpointBuffer(verifier);
}

LoadStatus parse_aligned(const uint8_t* buf, size_t size, PolicyModel* out, Err e) {
  if (!fb::CheckpointBufferHasIdentifier(buf)) {
    fail(e, "",
         "not a dia checkpoint: bytes 4..7 are '" + escape4(buf + 4) + "', expected '" +
             std::string(kFileIdentifier) + "'");
    return LoadStatus::kBadCheckpoint;
  }
  if (!verify_structure(buf, size)) {
    fail(e, "", "FlatBuffers verification failed (truncated or corrupt file)");
    return LoadStatus::kBadCheckpoint;
  }
  const size_t off = checksum_offset(buf);
  if (off == 0) {
    fail(e, "checksum", "missing");
    return LoadStatus::kBadCheckpoint;
  }
  const uint32_t stored = flatbuffers::ReadScalar<uint32_t>(buf + off);
  const uint32_t actual = buffer_crc(buf, size, off);
  if (stored != actual) {
    char msg[128];
    std::snprintf(msg, sizeof msg,
                  "CRC-32 mismatch (stored %08x, computed %08x): the file is corrupt or truncated",
                  stored, actual);
    fail(e, "checksum", msg);
    return LoadStatus::kBadCheckpoint;
  }
  // FlatBuffers lets tables share one vector, so a small file could decode into a huge
  // model. Sharing is legal (a writer may deduplicate identical weights), but decoding may
  // not allocate more than 4x the file's own floats (plus slack for tiny files).
  Budget budget;
  budget.limit = std::min<uint64_t>(Limits::kMaxTotalFloats, 4 * (size / sizeof(float)) + 65536);
  Decoder dec{budget, e};
  if (!dec.checkpoint(fb::GetCheckpoint(buf), *out)) return dec.status;
  if (!validate_impl(*out, e)) return LoadStatus::kBadCheckpoint;
  return LoadStatus::kOk;
}

// Removes a temporary file on every path out of write_file_atomic but success.
struct TempFile {
  std::string path;
  int fd = -1;
  bool keep = false;
  ~TempFile() {
    if (fd >= 0) ::close(fd);
    if (!keep && !path.empty()) ::unlink(path.c_str());
  }
};

[[noreturn]] void io_error(const std::string& what, const std::string& path, int err) {
  throw std::runtime_error("write_file_atomic: " + what + " '" + path + "': " + std::strerror(err));
}

}  // namespace

// ---- public API -----------------------------------------------------------------------

bool validate(const PolicyModel& model, std::string* error) { return validate_impl(model, error); }

namespace {
bool uses_v2(const MlpWeights& w) {
  return (w.activation != Activation::kMish && w.activation != Activation::kReLU) || !w.layer_norms.empty();
}
bool uses_v2(const DiffusionMlpWeights& w) { return w.cond_mlp.has_value() || uses_v2(w.mlp); }
}  // namespace

uint32_t required_schema_version(const PolicyModel& m) {
  bool v2 = m.normalization.obs_scaling != ObsScaling::kMinMaxClip || uses_v2(m.actor_pretrained) ||
            uses_v2(m.actor_finetuned);
  if (m.critics) {
    const CriticWeights& c = *m.critics;
    if (c.value) v2 = v2 || uses_v2(*c.value);
    for (const MlpWeights& h : c.q_heads) v2 = v2 || uses_v2(h);
    for (const MlpWeights& h : c.q_target_heads) v2 = v2 || uses_v2(h);
    if (c.inner_value) v2 = v2 || uses_v2(*c.inner_value);
  }
  return v2 ? 2 : 1;
}

std::vector<uint8_t> serialize(const PolicyModel& model) {
  std::string error;
  if (!validate_impl(model, &error))
    throw std::invalid_argument("dia checkpoint: refusing to write an invalid model: " + error);
  return detail::serialize_unchecked(model);
}

std::vector<uint8_t> detail::serialize_unchecked(const PolicyModel& model) {
  // Reserve roughly the final size so the builder does not regrow through every doubling.
  uint64_t n = model.normalization.obs_min.size() * 2 + model.normalization.action_min.size() * 2 +
               model.ddpm.betas.size() * 3;
  n += dmlp_floats(model.actor_pretrained) + dmlp_floats(model.actor_finetuned);
  if (model.critics) {
    const CriticWeights& c = *model.critics;
    if (c.value) n += mlp_floats(*c.value);
    for (const MlpWeights& m : c.q_heads) n += mlp_floats(m);
    for (const MlpWeights& m : c.q_target_heads) n += mlp_floats(m);
    if (c.inner_value) n += dmlp_floats(*c.inner_value);
  }
  Fbb fbb(static_cast<size_t>(n * sizeof(float) + 4096 + model.metadata.config_text.size()));

  const auto task = fbb.CreateString(model.metadata.task_name);
  const auto config = fbb.CreateString(model.metadata.config_text);
  const auto creator = fbb.CreateString(model.metadata.creator);
  const auto metadata = fb::CreateMetadata(fbb, task, config, creator);

  const Dimensions& d = model.dims;
  const auto dims = fb::CreateDimensions(fbb, d.obs_dim, d.action_dim, d.horizon_steps, d.act_steps,
                                         d.cond_steps);

  const Normalization& nm = model.normalization;
  const auto obs_min = floats(fbb, nm.obs_min);
  const auto obs_max = floats(fbb, nm.obs_max);
  const auto act_min = floats(fbb, nm.action_min);
  const auto act_max = floats(fbb, nm.action_max);
  const auto norm = fb::CreateNormalization(fbb, obs_min, obs_max, act_min, act_max,
                                            static_cast<fb::ObsScaling>(nm.obs_scaling));

  const DdpmConstants& q = model.ddpm;
  const auto betas = floats(fbb, q.betas);
  const auto abar = floats(fbb, q.alphas_cumprod);
  const auto abar_prev = floats(fbb, q.alphas_cumprod_prev);
  fb::DdpmBuilder ddpm_builder(fbb);
  ddpm_builder.add_denoising_steps(q.denoising_steps);
  ddpm_builder.add_ft_denoising_steps(q.ft_denoising_steps);
  ddpm_builder.add_betas(betas);
  ddpm_builder.add_alphas_cumprod(abar);
  ddpm_builder.add_alphas_cumprod_prev(abar_prev);
  ddpm_builder.add_denoised_clip_value(q.denoised_clip_value);
  ddpm_builder.add_randn_clip_value(q.randn_clip_value);
  if (q.final_action_clip_value)
    ddpm_builder.add_final_action_clip_value(*q.final_action_clip_value);
  ddpm_builder.add_min_sampling_denoising_std(q.min_sampling_denoising_std);
  ddpm_builder.add_min_logprob_denoising_std(q.min_logprob_denoising_std);
  const auto ddpm = ddpm_builder.Finish();

  const auto pre = write_diffusion_mlp(fbb, model.actor_pretrained);
  const auto ft = write_diffusion_mlp(fbb, model.actor_finetuned);

  flatbuffers::Offset<fb::Critics> critics = 0;
  if (model.critics) {
    const CriticWeights& c = *model.critics;
    const flatbuffers::Offset<fb::Mlp> value = c.value ? write_mlp(fbb, *c.value) : 0;
    const auto q_heads = write_mlps(fbb, c.q_heads);
    const auto q_targets = write_mlps(fbb, c.q_target_heads);
    const flatbuffers::Offset<fb::DiffusionMlp> inner =
        c.inner_value ? write_diffusion_mlp(fbb, *c.inner_value) : 0;
    critics = fb::CreateCritics(fbb, value, q_heads, q_targets, inner);
  }

  // The checksum field must be stored even while it is 0 (its default), so force defaults
  // for the root table only.
  fbb.ForceDefaults(true);
  const auto root = fb::CreateCheckpoint(fbb, required_schema_version(model), metadata, dims, norm, ddpm, pre, ft,
                                         critics, /*checksum=*/0);
  fbb.ForceDefaults(false);
  fb::FinishCheckpointBuffer(fbb, root);
  std::vector<uint8_t> bytes(fbb.GetBufferPointer(), fbb.GetBufferPointer() + fbb.GetSize());
  const size_t off = checksum_offset(bytes.data());
  flatbuffers::WriteScalar<uint32_t>(bytes.data() + off,
                                     buffer_crc(bytes.data(), bytes.size(), off));
  return bytes;
}

bool detail::reseal(uint8_t* data, size_t size) {
  if (!data || size < 8 || size >= FLATBUFFERS_MAX_BUFFER_SIZE ||
      reinterpret_cast<uintptr_t>(data) % alignof(uint64_t) != 0 ||
      !fb::CheckpointBufferHasIdentifier(data) || !verify_structure(data, size))
    return false;
  const size_t off = checksum_offset(data);
  if (off == 0) return false;
  flatbuffers::WriteScalar<uint32_t>(data + off, buffer_crc(data, size, off));
  return true;
}

uint32_t detail::crc32(const void* data, size_t size, uint32_t crc) {
  // Reflected polynomial 0xEDB88320, slicing-by-8 (eight table lookups per 8 bytes, a few
  // GB/s): the whole file is checked at every load, and a large checkpoint is tens of MB.
  static const auto tables = [] {
    std::array<std::array<uint32_t, 256>, 8> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[0][i] = c;
    }
    for (uint32_t i = 0; i < 256; ++i)
      for (size_t k = 1; k < 8; ++k) t[k][i] = (t[k - 1][i] >> 8) ^ t[0][t[k - 1][i] & 0xFFu];
    return t;
  }();
  const auto* p = static_cast<const uint8_t*>(data);
  crc = ~crc;
  while (size >= 8) {
    uint32_t lo, hi;
    std::memcpy(&lo, p, 4);  // little-endian host (static_assert above)
    std::memcpy(&hi, p + 4, 4);
    lo ^= crc;
    crc = tables[7][lo & 0xFFu] ^ tables[6][(lo >> 8) & 0xFFu] ^ tables[5][(lo >> 16) & 0xFFu] ^
          tables[4][lo >> 24] ^ tables[3][hi & 0xFFu] ^ tables[2][(hi >> 8) & 0xFFu] ^
          tables[1][(hi >> 16) & 0xFFu] ^ tables[0][hi >> 24];
    p += 8;
    size -= 8;
  }
  while (size--) crc = tables[0][(crc ^ *p++) & 0xFFu] ^ (crc >> 8);
  return ~crc;
}

namespace {

// The noexcept loaders' last resort: set *error if a message can still be built (building
// it may itself throw, e.g. std::bad_alloc), and never let that escape.
template <typename MakeMessage>
void set_error_noexcept(std::string* error, MakeMessage make) noexcept {
  if (!error) return;
  try {
    *error = make();
  } catch (...) {
  }
}

}  // namespace

LoadStatus parse_with_status(const void* data, size_t size, PolicyModel* out,
                             std::string* error) noexcept {
  try {
    if (!out) {
      fail(error, "", "output model pointer is NULL");
      return LoadStatus::kBadCheckpoint;
    }
    if (size == 0) {
      fail(error, "", "empty buffer");
      return LoadStatus::kBadCheckpoint;
    }
    if (!data) {
      fail(error, "", "data is NULL");
      return LoadStatus::kBadCheckpoint;
    }
    // Root offset + identifier at least; and below FlatBuffers' 2 GiB limit, which its
    // Verifier asserts rather than checks.
    if (size < 8) {
      fail(error, "", "buffer of " + std::to_string(size) + " bytes is too small for a checkpoint");
      return LoadStatus::kBadCheckpoint;
    }
    if (size >= FLATBUFFERS_MAX_BUFFER_SIZE) {
      fail(error, "",
           "buffer of " + std::to_string(size) + " bytes exceeds FlatBuffers' 2 GiB limit");
      return LoadStatus::kBadCheckpoint;
    }
    // The accessors read scalars in place, so the buffer must be aligned for them (the
    // Verifier checks alignment relative to the address). Copy a misaligned buffer.
    const auto* bytes = static_cast<const uint8_t*>(data);
    if (reinterpret_cast<uintptr_t>(bytes) % alignof(uint64_t) != 0) {
      std::vector<uint64_t> aligned((size + 7) / 8);
      std::memcpy(aligned.data(), bytes, size);
      return parse_aligned(reinterpret_cast<const uint8_t*>(aligned.data()), size, out, error);
    }
    return parse_aligned(bytes, size, out, error);
  } catch (const std::bad_alloc&) {
    set_error_noexcept(error, [&] { return std::string("out of memory while loading the checkpoint"); });
    return LoadStatus::kOutOfMemory;
  } catch (...) {
    set_error_noexcept(error, [&] { return std::string("unexpected error while loading the checkpoint"); });
    return LoadStatus::kBadCheckpoint;
  }
}

bool parse(const void* data, size_t size, PolicyModel* out, std::string* error) noexcept {
  return parse_with_status(data, size, out, error) == LoadStatus::kOk;
}

LoadStatus read_file_with_status(const std::string& path, PolicyModel* out,
                                 std::string* error) noexcept {
  try {
    // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer forever;
    // the mode check below refuses it (and every other non-regular file) at once.
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd < 0) {
      fail(error, "", "cannot open '" + path + "': " + std::strerror(errno));
      return LoadStatus::kIoError;
    }
    struct Closer {
      int fd;
      ~Closer() { ::close(fd); }
    } closer{fd};
    struct stat st {};
    if (::fstat(fd, &st) != 0) {
      fail(error, "", "cannot stat '" + path + "': " + std::strerror(errno));
      return LoadStatus::kIoError;
    }
    if (!S_ISREG(st.st_mode)) {
      fail(error, "", "'" + path + "' is not a regular file");
      return LoadStatus::kIoError;
    }
    const int flags = ::fcntl(fd, F_GETFL);
    if (flags >= 0) ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);  // plain blocking reads
    const auto size = static_cast<uint64_t>(st.st_size);
    if (size >= FLATBUFFERS_MAX_BUFFER_SIZE || size > Limits::kMaxFileBytes) {
      fail(error, "",
           "'" + path + "' is " + std::to_string(size) + " bytes, larger than any valid checkpoint (" +
               std::to_string(Limits::kMaxFileBytes) + " bytes at most)");
      return LoadStatus::kBadCheckpoint;
    }
    // uint64_t storage: 8-byte aligned, as parse() wants, without a second copy.
    std::vector<uint64_t> buf((size + 7) / 8);
    auto* p = reinterpret_cast<char*>(buf.data());
    size_t done = 0;
    while (done < size) {
      const ssize_t r = ::read(fd, p + done, size - done);
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) {
        fail(error, "", "cannot read '" + path + "': " + std::strerror(errno));
        return LoadStatus::kIoError;
      }
      if (r == 0) {
        fail(error, "", "'" + path + "' shrank while being read");
        return LoadStatus::kIoError;
      }
      done += static_cast<size_t>(r);
    }
    const LoadStatus s = parse_with_status(buf.data(), size, out, error);
    if (s != LoadStatus::kOk && error) *error = path + ": " + *error;
    return s;
  } catch (const std::bad_alloc&) {
    set_error_noexcept(error, [&] { return std::string("out of memory while reading '" + path + "'"); });
    return LoadStatus::kOutOfMemory;
  } catch (...) {
    return LoadStatus::kIoError;
  }
}

bool read_file(const std::string& path, PolicyModel* out, std::string* error) noexcept {
  return read_file_with_status(path, out, error) == LoadStatus::kOk;
}

void write_file_atomic(const std::string& path, const PolicyModel& model) {
  const std::vector<uint8_t> bytes = serialize(model);
  if (path.empty()) throw std::runtime_error("write_file_atomic: empty path");
  const size_t slash = path.find_last_of('/');
  const std::string dir =
      slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));

  // Same directory as the target, so rename() is atomic (same filesystem).
  TempFile tmp;
  std::string templ = path + ".tmp.XXXXXX";
  tmp.fd = ::mkstemp(templ.data());
  if (tmp.fd < 0) io_error("cannot create a temporary file next to", path, errno);
  tmp.path = templ;
  // mkstemp creates 0600; a checkpoint is an ordinary shareable file.
  if (::fchmod(tmp.fd, 0644) != 0) io_error("cannot chmod temporary file for", path, errno);
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t w = ::write(tmp.fd, bytes.data() + done, bytes.size() - done);
    if (w < 0 && errno == EINTR) continue;
    if (w < 0) io_error("cannot write", tmp.path, errno);
    done += static_cast<size_t>(w);
  }
  if (::fsync(tmp.fd) != 0) io_error("cannot fsync", tmp.path, errno);
  const int fd = tmp.fd;
  tmp.fd = -1;
  if (::close(fd) != 0) io_error("cannot close", tmp.path, errno);
  if (::rename(tmp.path.c_str(), path.c_str()) != 0)
    io_error("cannot rename temporary file to", path, errno);
  tmp.keep = true;
  // Make the rename itself durable. Filesystems that cannot fsync a directory say EINVAL.
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) io_error("cannot open the directory of", path, errno);
  const int rc = ::fsync(dfd);
  const int err = errno;
  ::close(dfd);
  if (rc != 0 && err != EINVAL) io_error("cannot fsync the directory of", path, err);
}

// ---- equality -------------------------------------------------------------------------

namespace {

bool differ(Err where, const std::string& field) {
  if (where) *where = field;
  return false;
}

bool eq_floats(const std::vector<float>& a, const std::vector<float>& b, const std::string& f,
               Err w) {
  if (a.size() != b.size()) return differ(w, f + " (length)");
  if (!a.empty() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) != 0) {
    for (size_t i = 0; i < a.size(); ++i)
      if (std::memcmp(&a[i], &b[i], sizeof(float)) != 0) return differ(w, at(f, i));
  }
  return true;
}

bool eq_float(float a, float b, const std::string& f, Err w) {
  return std::memcmp(&a, &b, sizeof a) == 0 || differ(w, f);
}

bool eq_linear(const LinearWeights& a, const LinearWeights& b, const std::string& p, Err w) {
  if (a.in != b.in) return differ(w, p + ".in");
  if (a.out != b.out) return differ(w, p + ".out");
  return eq_floats(a.weight, b.weight, p + ".weight", w) &&
         eq_floats(a.bias, b.bias, p + ".bias", w);
}

bool eq_mlp(const MlpWeights& a, const MlpWeights& b, const std::string& p, Err w) {
  if (a.activation != b.activation) return differ(w, p + ".activation");
  if (a.residual_style != b.residual_style) return differ(w, p + ".residual_style");
  if (a.layers.size() != b.layers.size()) return differ(w, p + ".layers (count)");
  for (size_t i = 0; i < a.layers.size(); ++i)
    if (!eq_linear(a.layers[i], b.layers[i], at(p + ".layers", i), w)) return false;
  if (a.layer_norms.size() != b.layer_norms.size()) return differ(w, p + ".layer_norms (count)");
  for (size_t i = 0; i < a.layer_norms.size(); ++i) {
    const std::string np = at(p + ".layer_norms", i);
    if (!eq_floats(a.layer_norms[i].weight, b.layer_norms[i].weight, np + ".weight", w) ||
        !eq_floats(a.layer_norms[i].bias, b.layer_norms[i].bias, np + ".bias", w) ||
        !eq_float(a.layer_norms[i].eps, b.layer_norms[i].eps, np + ".eps", w))
      return false;
  }
  return true;
}

bool eq_mlps(const std::vector<MlpWeights>& a, const std::vector<MlpWeights>& b,
             const std::string& p, Err w) {
  if (a.size() != b.size()) return differ(w, p + " (count)");
  for (size_t i = 0; i < a.size(); ++i)
    if (!eq_mlp(a[i], b[i], at(p, i), w)) return false;
  return true;
}

bool eq_dmlp(const DiffusionMlpWeights& a, const DiffusionMlpWeights& b, const std::string& p,
             Err w) {
  if (a.time_dim != b.time_dim) return differ(w, p + ".time_dim");
  if (a.cond_mlp.has_value() != b.cond_mlp.has_value())
    return differ(w, p + ".cond_mlp (presence)");
  if (a.cond_mlp && !eq_mlp(*a.cond_mlp, *b.cond_mlp, p + ".cond_mlp", w)) return false;
  return eq_linear(a.time_fc1, b.time_fc1, p + ".time_fc1", w) &&
         eq_linear(a.time_fc2, b.time_fc2, p + ".time_fc2", w) &&
         eq_mlp(a.mlp, b.mlp, p + ".mlp", w);
}

}  // namespace

bool models_equal(const PolicyModel& a, const PolicyModel& b, std::string* w) {
  if (a.schema_version != b.schema_version) return differ(w, "schema_version");
  if (a.metadata.task_name != b.metadata.task_name) return differ(w, "metadata.task_name");
  if (a.metadata.config_text != b.metadata.config_text) return differ(w, "metadata.config_text");
  if (a.metadata.creator != b.metadata.creator) return differ(w, "metadata.creator");
  if (a.dims.obs_dim != b.dims.obs_dim) return differ(w, "dimensions.obs_dim");
  if (a.dims.action_dim != b.dims.action_dim) return differ(w, "dimensions.action_dim");
  if (a.dims.horizon_steps != b.dims.horizon_steps) return differ(w, "dimensions.horizon_steps");
  if (a.dims.act_steps != b.dims.act_steps) return differ(w, "dimensions.act_steps");
  if (a.dims.cond_steps != b.dims.cond_steps) return differ(w, "dimensions.cond_steps");
  const Normalization &na = a.normalization, &nb = b.normalization;
  if (!eq_floats(na.obs_min, nb.obs_min, "normalization.obs_min", w) ||
      !eq_floats(na.obs_max, nb.obs_max, "normalization.obs_max", w) ||
      !eq_floats(na.action_min, nb.action_min, "normalization.action_min", w) ||
      !eq_floats(na.action_max, nb.action_max, "normalization.action_max", w))
    return false;
  if (na.obs_scaling != nb.obs_scaling) return differ(w, "normalization.obs_scaling");
  const DdpmConstants &qa = a.ddpm, &qb = b.ddpm;
  if (qa.denoising_steps != qb.denoising_steps) return differ(w, "ddpm.denoising_steps");
  if (qa.ft_denoising_steps != qb.ft_denoising_steps) return differ(w, "ddpm.ft_denoising_steps");
  if (!eq_floats(qa.betas, qb.betas, "ddpm.betas", w) ||
      !eq_floats(qa.alphas_cumprod, qb.alphas_cumprod, "ddpm.alphas_cumprod", w) ||
      !eq_floats(qa.alphas_cumprod_prev, qb.alphas_cumprod_prev, "ddpm.alphas_cumprod_prev", w) ||
      !eq_float(qa.denoised_clip_value, qb.denoised_clip_value, "ddpm.denoised_clip_value", w) ||
      !eq_float(qa.randn_clip_value, qb.randn_clip_value, "ddpm.randn_clip_value", w) ||
      !eq_float(qa.min_sampling_denoising_std, qb.min_sampling_denoising_std,
                "ddpm.min_sampling_denoising_std", w) ||
      !eq_float(qa.min_logprob_denoising_std, qb.min_logprob_denoising_std,
                "ddpm.min_logprob_denoising_std", w))
    return false;
  if (qa.final_action_clip_value.has_value() != qb.final_action_clip_value.has_value())
    return differ(w, "ddpm.final_action_clip_value (presence)");
  if (qa.final_action_clip_value &&
      !eq_float(*qa.final_action_clip_value, *qb.final_action_clip_value,
                "ddpm.final_action_clip_value", w))
    return false;
  if (!eq_dmlp(a.actor_pretrained, b.actor_pretrained, "actor_pretrained", w) ||
      !eq_dmlp(a.actor_finetuned, b.actor_finetuned, "actor_finetuned", w))
    return false;
  if (a.critics.has_value() != b.critics.has_value()) return differ(w, "critics (presence)");
  if (a.critics) {
    const CriticWeights &ca = *a.critics, &cb = *b.critics;
    if (ca.value.has_value() != cb.value.has_value()) return differ(w, "critics.value (presence)");
    if (ca.value && !eq_mlp(*ca.value, *cb.value, "critics.value", w)) return false;
    if (!eq_mlps(ca.q_heads, cb.q_heads, "critics.q_heads", w) ||
        !eq_mlps(ca.q_target_heads, cb.q_target_heads, "critics.q_target_heads", w))
      return false;
    if (ca.inner_value.has_value() != cb.inner_value.has_value())
      return differ(w, "critics.inner_value (presence)");
    if (ca.inner_value && !eq_dmlp(*ca.inner_value, *cb.inner_value, "critics.inner_value", w))
      return false;
  }
  return true;
}

}  // namespace dia::checkpoint
