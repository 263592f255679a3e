// Models shared by the checkpoint suites (round trip, bad input, fuzz).
#pragma once

#include <cstdint>
#include <cstring>
#include <vector>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"

namespace dia::checkpoint::testing {

// Small but complete: every optional part present (critics of all kinds, final clip), so a
// few kilobytes exercise every table of the schema.
inline RandomModelSpec small_full_spec() {
  RandomModelSpec s;
  s.obs_dim = 3;
  s.action_dim = 2;
  s.horizon_steps = 2;
  s.act_steps = 1;
  s.cond_steps = 2;
  s.denoising_steps = 4;
  s.ft_denoising_steps = 2;
  s.final_action_clip_value = 1.0f;
  s.mlp_dims = {8, 8, 8};
  s.time_dim = 4;
  s.residual_style = true;
  s.activation = Activation::kMish;
  s.with_value = true;
  s.num_q_heads = 2;
  s.with_q_targets = true;
  s.with_inner_value = true;
  s.critic_mlp_dims = {6};
  s.critic_residual_style = false;
  s.inner_value_time_dim = 4;
  s.task_name = "small";
  s.config_text = "denoising_steps: 4\n";
  return s;
}

inline PolicyModel small_full_model(uint64_t seed = 1) {
  return make_random_model(small_full_spec(), seed);
}

// 8-byte aligned copy of a serialized buffer (parse() copies misaligned input itself, but
// tests that mutate in place want the aligned fast path and reseal() needs it).
struct AlignedBytes {
  std::vector<uint64_t> storage;
  size_t size = 0;
  explicit AlignedBytes(const std::vector<uint8_t>& b)
      : storage((b.size() + 7) / 8), size(b.size()) {
    if (size) std::memcpy(storage.data(), b.data(), size);
  }
  uint8_t* data() { return reinterpret_cast<uint8_t*>(storage.data()); }
};

}  // namespace dia::checkpoint::testing
