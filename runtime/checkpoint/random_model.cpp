#include "runtime/checkpoint/random_model.h"

#include <cmath>
#include <stdexcept>

#include "dia.h"  // DIA_VERSION_*
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/ddpm.h"
#include "runtime/rng.h"

namespace dia::checkpoint {
namespace {

// nn.Linear.reset_parameters(): kaiming_uniform(a = sqrt(5)) on the weight is
// U(-1/sqrt(fan_in), 1/sqrt(fan_in)), and the bias uses the same bound.
LinearWeights random_linear(int32_t in, int32_t out, PhiloxStream& rng) {
  if (in <= 0 || out <= 0)
    throw std::invalid_argument("make_random_model: layer widths must be positive");
  LinearWeights l;
  l.in = in;
  l.out = out;
  const double bound = 1.0 / std::sqrt(static_cast<double>(in));
  l.weight.resize(static_cast<size_t>(in) * static_cast<size_t>(out));
  for (float& w : l.weight) w = static_cast<float>((2.0 * rng.uniform() - 1.0) * bound);
  l.bias.resize(static_cast<size_t>(out));
  for (float& b : l.bias) b = static_cast<float>((2.0 * rng.uniform() - 1.0) * bound);
  return l;
}

// DPPO's MLP (residual_style false) or ResidualMLP (true), SPEC 2.
MlpWeights random_mlp(int32_t in, int32_t out, const std::vector<int32_t>& dims, bool residual,
                      Activation act, PhiloxStream& rng) {
  MlpWeights m;
  m.activation = act;
  m.residual_style = residual;
  if (residual) {
    if (dims.empty() || dims.size() % 2 == 0)
      throw std::invalid_argument(
          "make_random_model: residual_style needs an odd number of mlp_dims (>= 1)");
    const int32_t h = dims[0];
    for (int32_t w : dims)
      if (w != h)
        throw std::invalid_argument("make_random_model: residual_style needs equal mlp_dims");
    m.layers.push_back(random_linear(in, h, rng));
    for (size_t i = 1; i < dims.size(); ++i) m.layers.push_back(random_linear(h, h, rng));
    m.layers.push_back(random_linear(h, out, rng));
  } else {
    int32_t prev = in;
    for (int32_t w : dims) {
      m.layers.push_back(random_linear(prev, w, rng));
      prev = w;
    }
    m.layers.push_back(random_linear(prev, out, rng));
  }
  return m;
}

DiffusionMlpWeights random_diffusion_mlp(int32_t in_without_time, int32_t out, int32_t time_dim,
                                         const std::vector<int32_t>& dims, bool residual,
                                         Activation act, PhiloxStream& rng) {
  DiffusionMlpWeights d;
  d.time_dim = time_dim;
  d.time_fc1 = random_linear(time_dim, 2 * time_dim, rng);
  d.time_fc2 = random_linear(2 * time_dim, time_dim, rng);
  d.mlp = random_mlp(in_without_time + time_dim, out, dims, residual, act, rng);
  return d;
}

}  // namespace

std::string RandomModelSpec::default_creator() {
  return "dia " + std::to_string(DIA_VERSION_MAJOR) + "." + std::to_string(DIA_VERSION_MINOR) + "." +
         std::to_string(DIA_VERSION_PATCH) + " make_random_model";
}

PolicyModel make_random_model(const RandomModelSpec& s, uint64_t seed) {
  PolicyModel m;
  m.metadata.task_name = s.task_name;
  m.metadata.config_text = s.config_text;
  m.metadata.creator = s.creator;

  m.dims.obs_dim = s.obs_dim;
  m.dims.action_dim = s.action_dim;
  m.dims.horizon_steps = s.horizon_steps;
  m.dims.act_steps = s.act_steps;
  m.dims.cond_steps = s.cond_steps;
  if (s.obs_dim <= 0 || s.action_dim <= 0 || s.horizon_steps <= 0 || s.cond_steps <= 0 ||
      s.denoising_steps <= 0)
    throw std::invalid_argument("make_random_model: dimensions and K must be positive");

  m.normalization.obs_min.assign(static_cast<size_t>(s.obs_dim), s.obs_min);
  m.normalization.obs_max.assign(static_cast<size_t>(s.obs_dim), s.obs_max);
  m.normalization.action_min.assign(static_cast<size_t>(s.action_dim), s.action_min);
  m.normalization.action_max.assign(static_cast<size_t>(s.action_dim), s.action_max);

  fill_cosine_schedule(s.denoising_steps, m.ddpm);
  m.ddpm.ft_denoising_steps = s.ft_denoising_steps;
  m.ddpm.final_action_clip_value = s.final_action_clip_value;

  const int32_t chunk = s.horizon_steps * s.action_dim;
  const int32_t obs = s.cond_steps * s.obs_dim;
  PhiloxStream rng(seed, 0);
  m.actor_pretrained = random_diffusion_mlp(chunk + obs, chunk, s.time_dim, s.mlp_dims,
                                            s.residual_style, s.activation, rng);
  m.actor_finetuned = m.actor_pretrained;  // fine-tuning starts from the pre-trained actor

  if (s.with_value || s.num_q_heads > 0 || s.with_inner_value) {
    CriticWeights& c = m.critics.emplace();
    if (s.with_value)
      c.value =
          random_mlp(obs, 1, s.critic_mlp_dims, s.critic_residual_style, s.critic_activation, rng);
    for (int32_t i = 0; i < s.num_q_heads; ++i)  // independently initialised heads (SPEC 2)
      c.q_heads.push_back(random_mlp(obs + chunk, 1, s.critic_mlp_dims, s.critic_residual_style,
                                     s.critic_activation, rng));
    if (s.with_q_targets) c.q_target_heads = c.q_heads;
    if (s.with_inner_value)
      c.inner_value =
          random_diffusion_mlp(obs + chunk, 1, s.inner_value_time_dim, s.critic_mlp_dims,
                               s.critic_residual_style, s.critic_activation, rng);
  }

  std::string error;
  if (!validate(m, &error))
    throw std::invalid_argument("make_random_model: spec gives an invalid model: " + error);
  m.schema_version = required_schema_version(m);  // what a reader of its file reports
  return m;
}

std::optional<RandomModelSpec> preset_spec(std::string_view name) {
  RandomModelSpec s;
  s.task_name = std::string(name);
  if (name == "avoid") {
    s.obs_dim = 4, s.action_dim = 2, s.horizon_steps = 4, s.act_steps = 4;
    s.mlp_dims = {512, 512, 512}, s.activation = Activation::kReLU, s.time_dim = 16;
    s.denoising_steps = 20, s.ft_denoising_steps = 10;
  } else if (name == "lift") {
    s.obs_dim = 19, s.action_dim = 7, s.horizon_steps = 4, s.act_steps = 4;
    s.mlp_dims = {512, 512, 512}, s.activation = Activation::kMish, s.time_dim = 16;
    s.denoising_steps = 20, s.ft_denoising_steps = 10;
  } else if (name == "square") {
    s.obs_dim = 23, s.action_dim = 7, s.horizon_steps = 4, s.act_steps = 4;
    s.mlp_dims = {1024, 1024, 1024}, s.activation = Activation::kMish, s.time_dim = 32;
    s.denoising_steps = 20, s.ft_denoising_steps = 10;
  } else if (name == "one-leg") {
    s.obs_dim = 58, s.action_dim = 10, s.horizon_steps = 8, s.act_steps = 8;
    s.mlp_dims = std::vector<int32_t>(7, 1024), s.activation = Activation::kMish;
    s.time_dim = 32, s.denoising_steps = 100, s.ft_denoising_steps = 5;
  } else if (name == "tiny") {
    s.obs_dim = 3, s.action_dim = 2, s.horizon_steps = 2, s.act_steps = 2;
    s.mlp_dims = {16}, s.activation = Activation::kMish, s.time_dim = 4;
    s.denoising_steps = 5, s.ft_denoising_steps = 3;
  } else {
    return std::nullopt;
  }
  s.residual_style = true;
  return s;
}

}  // namespace dia::checkpoint
