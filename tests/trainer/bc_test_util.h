// Shared by the BC tests: a small synthetic demonstration set with a deterministic
// action, a = 0.5 sin(3 obs0) + 0.3 obs1, observations uniform in [-1, 1]^2.
#pragma once

#include <cmath>
#include <cstdint>

#include "runtime/rng.h"
#include "trainer/dataset/robomimic_hdf5.h"

namespace dia::test {

inline data::DemoSet deterministic_set(int episodes, int len, uint64_t seed) {
  PhiloxStream rng(seed, 9);
  data::DemoSet set;
  set.env_name = "synthetic";
  set.action_dim = 1;
  for (int e = 0; e < episodes; ++e) {
    data::DemoEpisode ep;
    ep.num_samples = len;
    ep.obs_width["state"] = 2;
    for (int s = 0; s < len; ++s) {
      const float o0 = static_cast<float>(2 * rng.uniform() - 1), o1 = static_cast<float>(2 * rng.uniform() - 1);
      ep.obs["state"].push_back(o0);
      ep.obs["state"].push_back(o1);
      ep.actions.push_back(0.5f * std::sin(3.0f * o0) + 0.3f * o1);
    }
    set.episodes.push_back(ep);
  }
  return set;
}

}  // namespace dia::test
