// A valid PolicyModel with random weights, for tests, benchmarks and the demo before the
// trainer exists. Library target: dia_random_model (it needs dia_runtime's cosine
// schedule, which dia_checkpoint itself must not depend on).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "runtime/model.h"

namespace dia::checkpoint {

struct RandomModelSpec {
  // Dimensions (SPEC 1). The defaults are the Avoid configuration of issue 2.
  int32_t obs_dim = 4;
  int32_t action_dim = 2;
  int32_t horizon_steps = 4;
  int32_t act_steps = 4;
  int32_t cond_steps = 1;
  // DDPM (SPEC 3): K and K_ft; the schedule is dia::fill_cosine_schedule(K).
  int32_t denoising_steps = 20;
  int32_t ft_denoising_steps = 10;
  std::optional<float> final_action_clip_value;  // unset = no final clip
  // Actor (SPEC 2).
  std::vector<int32_t> mlp_dims = {512, 512, 512};
  int32_t time_dim = 16;
  bool residual_style = true;
  Activation activation = Activation::kReLU;
  // Normalisation: every obs dimension gets [obs_min, obs_max], every action dimension
  // [action_min, action_max].
  float obs_min = -1.0f, obs_max = 1.0f;
  float action_min = -1.0f, action_max = 1.0f;
  // Critics: added (CriticWeights present) when any of these asks for one.
  bool with_value = false;        // outer V(s)
  int32_t num_q_heads = 0;        // Q ensemble size (0 = none)
  bool with_q_targets = true;     // q_target_heads = copies of q_heads
  bool with_inner_value = false;  // V_k(s, x_k, k)
  std::vector<int32_t> critic_mlp_dims = {256, 256, 256};
  bool critic_residual_style = false;
  Activation critic_activation = Activation::kMish;
  int32_t inner_value_time_dim = 32;  // SPEC 2: V_k's embedding width
  // Metadata.
  std::string task_name = "random";
  std::string config_text;
  std::string creator = default_creator();
  // "dia MAJOR.MINOR.PATCH make_random_model", from include/dia.h's DIA_VERSION_*, the
  // version's one home (a literal here went stale at "dia 0.1.0").
  static std::string default_creator();
};

// PyTorch nn.Linear's default initialisation (weights and biases uniform in
// +-1/sqrt(fan_in)) drawn from dia::PhiloxStream(seed, stream 0) layer by layer in the order
// actor time_fc1, time_fc2, mlp layers, then value, q heads, inner value; the fine-tuned
// actor and the Q targets are exact copies. Throws std::invalid_argument if the result would
// not pass validate() (e.g. residual_style with an even number of mlp_dims).
PolicyModel make_random_model(const RandomModelSpec& spec, uint64_t seed);

// The configurations of issue 2's benchmark (the paper's hyperparameter table), by name:
// "avoid" (obs 4, act 2, Ta 4, residual [512]^3 ReLU, time_dim 16, K 20, K_ft 10),
// "lift" (19, 7, 4, [512]^3 Mish, 16, 20/10), "square" (23, 7, 4, [1024]^3 Mish, 32, 20/10),
// "one-leg" (58, 10, 8, [1024]^7 Mish, 32, 100/5), and "tiny" (3, 2, 2, residual [16] Mish,
// time_dim 4, K 5, K_ft 3: fast enough for tests in any build). task_name = the name.
// Empty for an unknown name.
std::optional<RandomModelSpec> preset_spec(std::string_view name);

}  // namespace dia::checkpoint
