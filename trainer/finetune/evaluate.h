// Rollouts of a checkpoint outside training: `dia eval`, the trainer's periodic
// deterministic evaluation, path plots and the results bench. Same sampler as a
// controller (runtime Session), one episode per environment per round.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "runtime/model.h"

namespace dia::finetune {

struct EvalOptions {
  std::string task = "avoid";
  int episodes = 50;
  bool deterministic = true;
  uint64_t seed = 0;          // session noise and env reset seeds
  int n_envs = 50;            // parallel envs per round (<= episodes)
  int n_threads = 2;
  int max_episode_steps = 0;  // 0 = the task's own
  std::string plant = "tracking", timing = "d3il", collision_check = "step";  // Avoid (models/env.h)
  std::string robot = "panda";  // Kitchen (models/env.h)
  // >= 0: DPPO's chunk criterion with this threshold. < 0: the task's own criterion
  // (Env::success_criterion: Avoid and Lift DPPO's with their threshold, Kitchen full-task).
  double success_threshold = -1;
  bool record_paths = false;  // keep every episode's end-effector path
  bool record_completions = false;  // keep every episode's subtask completion order (Kitchen)
};

struct EvalResult {
  int episodes = 0;
  double mean_return = 0, sd_return = 0;
  double success_rate = 0;
  // Mean over successful episodes (the criterion of success_rate) of the env step at
  // which the task's per-step success condition first held (NaN when none succeeded).
  double mean_time_to_first_success = 0;
  std::vector<double> returns;
  std::vector<uint8_t> success;
  std::vector<int> first_success_step;  // -1 = never
  std::vector<std::vector<float>> paths;  // per episode: x0, y0, x1, y1, ... (record_paths)
  std::vector<uint8_t> collided;          // per episode: any collision (record_paths)
  // Per episode, the mode each row latched by its end (StepInfo::modes; -1 = never, and
  // always -1 for tasks without modes). Avoid: row 1 is 0 = passed obstacle 1 on the left
  // (x < 0.5), 1 = on the right; row 3's mode 5 is the rewarded goal.
  std::vector<std::array<int8_t, 3>> modes;
  // Per episode (record_completions), the subtasks in the order completed: StepInfo::completed's
  // new bits, step by step, in element order within a step (Kitchen's own order).
  std::vector<std::vector<int>> completion_orders;
};

// Episodes per latched mode of each row (modes 0..8, Avoid's numbering); all zero for
// tasks without modes.
std::array<std::array<int, 9>, 3> mode_counts(const EvalResult& r);

EvalResult evaluate_policy(const PolicyModel& model, const EvalOptions& opt);

// Paths are drawn by the CLI (trainer/cli/avoid_plot.h), the one Avoid arena plotter.

}  // namespace dia::finetune
