// models_equal(): every field, floats compared bitwise, the first difference named.
#include <cstring>
#include <string>
#include <vector>

#include "runtime/checkpoint/checkpoint_internal.h"

namespace dia::checkpoint {
using namespace internal;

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
  if (a.bf16 != b.bf16) return differ(w, p + ".bf16");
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
