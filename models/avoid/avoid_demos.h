// The Avoid scripted demonstrator: smooth, varied, human-like paths through chosen gaps.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "models/demos.h"

namespace dia::models::avoid {

// The two routes of a variant (DPPO's d56_r12, d57_r12, d58_r12): rows 1 and 2 always in
// modes 1 and 2, row 3 in mode 5 or the variant's second mode.
struct Variant {
  std::string name;  // "m1", "m2", "m3"
  std::array<int, 2> final_modes;
};
// Throws std::invalid_argument for anything but m1, m2, m3.
Variant variant_by_name(const std::string& name);

// One demonstration through modes (1, 2, final_mode), final_mode in 5..8. Samples paths
// from `seed` until one passes (no collision, intended modes latched, y > 0.4 reached),
// at most max_attempts; throws std::runtime_error if none does.
Demo make_demo(int final_mode, uint64_t seed, int max_attempts = 500);

// `episodes` demonstrations of a variant: even episodes end in mode 5, odd ones in the
// variant's second mode (equal shares). Episode i uses derive_seed(seed, i, 0).
std::vector<Demo> make_demos(const std::string& variant, int episodes, uint64_t seed);

constexpr int kDemoMaxSteps = 200;

}  // namespace dia::models::avoid
