// The Kitchen scripted demonstrators: one waypoint controller per subtask (hook and pull
// the microwave door, grasp and carry the kettle, push a lever, push the slide door),
// composed into episodes that solve a plan of subtasks in order, and the three D4RL-like
// demonstration sets (TASKS.md "Franka Kitchen-like", models/README.md "Kitchen").
#pragma once

#include <string>
#include <vector>

#include "models/demos.h"

namespace dia::models::kitchen {

// complete: every demonstration solves microwave, kettle, light switch, slide cabinet in
//   that order (D4RL kitchen-complete: 17 demos). Task "kitchen".
// partial: play-like (D4RL kitchen-partial: 17 of 551 solve the four targets, 215 three,
//   237 two, the rest one), the others padded with the non-target burners. Task "kitchen".
// mixed: no demonstration solves the four targets microwave, kettle, bottom burner, light
//   switch (D4RL kitchen-mixed: 233 of 551 solve three), padded with the non-targets top
//   burner and slide cabinet. Task "kitchen_mixed".
struct Variant {
  std::string name;  // "complete", "partial", "mixed"
  std::string task;  // the env the set is recorded in: "kitchen" or "kitchen_mixed"
  int default_episodes;
};
// Throws std::invalid_argument naming the variant if unknown.
const Variant& variant_by_name(const std::string& name);

// A demonstrator's style: the largest normalised action, how hard it corrects, the size of
// its OU wobble, and its chance per step of a pause (2-6 steps).
struct Style {
  double speed = 1.0, gain = 1.0, noise = 0.02, hesitate = 0.0;
};

// One episode of `task` (reset with `seed`) that works through `plan` (element indices)
// in order with `style`. It stops a few steps after the last planned subtask completed,
// when the env ends the episode (all four targets), or at max_steps. Demo::subtasks lists
// every subtask that completed, Demo::success is "all four targets", Demo::label the
// completion order ("microwave-kettle-light-slide").
Demo make_demo(const std::string& task, const std::vector<int>& plan, const Style& style,
               uint64_t seed, int max_steps = 280);

// The plans of a variant's set of `episodes` demonstrations (drawn with `seed`).
std::vector<std::vector<int>> make_plans(const std::string& variant, int episodes, uint64_t seed);

// `episodes` demonstrations of a variant: plan i and a style drawn for episode i, the
// episode seeded with derive_seed(seed, i, attempt). An episode that misses a planned
// subtask (or completes an unplanned one) is drawn again with the next attempt (at most
// 20; Demo::attempts counts them), so the set's statistics are its plans'.
std::vector<Demo> make_demos(const std::string& variant, int episodes, uint64_t seed);

}  // namespace dia::models::kitchen
