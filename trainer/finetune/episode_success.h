// Whether a fine-tuning or evaluation episode succeeded: one rule for dia eval's episodes
// (evaluate.cpp) and the rollout's train_success (finetune_rollout.cpp), so the two rates
// always mean the same thing.
#pragma once

#include <cmath>
#include <limits>
#include <optional>

namespace dia::finetune {

struct SuccessRule {
  // true: the task's per-step success (some executed step had StepInfo::success; Kitchen's
  // full-task success, models::Env::SuccessCriterion::kStepSuccess). false: DPPO's chunk
  // criterion, best chunk reward / act_steps >= threshold.
  bool step_success = false;
  double threshold = std::numeric_limits<double>::quiet_NaN();

  // An explicit threshold (a config's env.best_reward_threshold_for_success, dia eval's
  // --success-threshold) always selects DPPO's criterion; otherwise the task's own.
  static SuccessRule make(std::optional<double> explicit_threshold, bool task_uses_step_success,
                          double task_threshold) {
    SuccessRule r;
    r.step_success = !explicit_threshold && task_uses_step_success;
    r.threshold = explicit_threshold.value_or(task_threshold);
    return r;
  }
  // False when nothing defines success (an external env with no threshold): no rate.
  bool defined() const { return step_success || !std::isnan(threshold); }
  // best_chunk: the episode's best chunk reward / act_steps; first_success_step: the env
  // step at which StepInfo::success first held, -1 if never.
  bool operator()(double best_chunk, int first_success_step) const {
    return step_success ? first_success_step >= 0 : best_chunk >= threshold;
  }
};

}  // namespace dia::finetune
