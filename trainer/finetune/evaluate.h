// Rollouts of a checkpoint outside training: `dia eval`, the trainer's periodic
// deterministic evaluation, path plots and the results bench. Same sampler as a
// controller (runtime Session), one episode per environment per round.
#pragma once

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
  double success_threshold = -1;  // < 0: the task's best_reward_threshold_for_success
  bool record_paths = false;  // keep every episode's end-effector path
};

struct EvalResult {
  int episodes = 0;
  double mean_return = 0, sd_return = 0;
  double success_rate = 0;
  // Mean over successful episodes of the env step at which the task's success condition
  // first held (NaN when no episode succeeded).
  double mean_time_to_first_success = 0;
  std::vector<double> returns;
  std::vector<uint8_t> success;
  std::vector<int> first_success_step;  // -1 = never
  std::vector<std::vector<float>> paths;  // per episode: x0, y0, x1, y1, ... (record_paths)
  std::vector<uint8_t> collided;          // per episode: any collision (record_paths)
};

EvalResult evaluate_policy(const PolicyModel& model, const EvalOptions& opt);

// Paths are drawn by the CLI (trainer/cli/avoid_plot.h), the one Avoid arena plotter.

}  // namespace dia::finetune
