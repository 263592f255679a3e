// The Lift scripted demonstrators: six "humans" of differing skill (TASKS.md,
// "Multi-human" demonstrations).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "models/demos.h"

namespace dia::models::lift {

constexpr int kNumProfiles = 6;
// Profile names, best to worst: their parameters are in lift_demos.cpp.
const std::array<std::string, kNumProfiles>& profile_names();

// One demonstration by `profile` (0..5) of the episode seeded with `seed`. The episode
// ends some steps after success, or at max_steps; Demo::success says which.
Demo make_demo(int profile, uint64_t seed, int max_steps = 600);

// `episodes` demonstrations, episode i by profile i % 6 with derive_seed(seed, i, 0).
std::vector<Demo> make_demos(int episodes, uint64_t seed);

}  // namespace dia::models::lift
