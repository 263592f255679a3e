// The Avoid scripted demonstrator: smooth, varied paths through chosen gaps that move like
// D3IL's human teleoperators.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "models/demos.h"
#include "models/env.h"

namespace dia::models::avoid {

// The two routes of a variant (DPPO's d56_r12, d57_r12, d58_r12): rows 1 and 2 always in
// modes 1 and 2, row 3 in mode 5 or the variant's second mode.
struct Variant {
  std::string name;  // "m1", "m2", "m3"
  std::array<int, 2> final_modes;
};
// Throws std::invalid_argument for anything but m1, m2, m3.
Variant variant_by_name(const std::string& name);

// The demonstrator moves like D3IL's humans (TASKS.md): at most kDemoSpeedCap per axis per
// step, never backwards in y, kDemoMinLength..kDemoMaxLength steps, ending with a few
// steps at rest. It plans the desired path only; the env (env_options: the default
// tracking plant and D3IL timing unless told otherwise) decides whether it passes.
constexpr double kDemoSpeedCap = 0.0125;
constexpr float kDemoSpeedCapF = 0.0125f;
constexpr int kDemoMinLength = 60, kDemoMaxLength = 106;
constexpr int kDemoMaxSteps = 200;  // the demonstrator's env episode length (a bound only)

// One demonstration through modes (1, 2, final_mode), final_mode in 5..8. Samples paths
// from `seed` until one passes in the env (no collision, intended modes latched, actual
// y > 0.4 at the end, length in range), at most max_attempts; throws std::runtime_error
// if none does. obs[t] is the state the action was chosen from (desired, actual), as
// D3IL records it; with D3IL timing it is also what env.step(actions[t]) returns.
Demo make_demo(int final_mode, uint64_t seed, int max_attempts = 500, const EnvOptions& env_options = {});

// `episodes` demonstrations of a variant: even episodes end in mode 5, odd ones in the
// variant's second mode (equal shares). Episode i uses derive_seed(seed, i, 0).
std::vector<Demo> make_demos(const std::string& variant, int episodes, uint64_t seed,
                             const EnvOptions& env_options = {});

// DPPO's set size: 8 demonstrations per variant (4 per route).
constexpr int kDefaultEpisodes = 8;

}  // namespace dia::models::avoid
