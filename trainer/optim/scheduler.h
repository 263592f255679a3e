// DPPO's learning-rate schedule, util/scheduler.py CosineAnnealingWarmupRestarts (from
// katsura-jp/pytorch-cosine-annealing-with-warmup), reproduced step for step including its
// construction quirk: the learning rate before the first step() is min_lr (init_lr), not
// the warmup formula. DPPO steps it once per epoch (BC) or per iteration (fine-tuning).
//   warmup (step_in_cycle < warmup_steps): lr = min_lr + (max_lr - min_lr) s / warmup_steps
//   after: lr = min_lr + (max_lr - min_lr) (1 + cos(pi (s - warmup)/(cycle - warmup))) / 2
//   a cycle ends after cur_cycle_steps steps; the next has
//   int((cur - warmup) cycle_mult) + warmup steps and max_lr = base_max_lr gamma^cycle.
#pragma once

#include <cstdint>

namespace dia::optim {

struct CosineWarmupConfig {
  int64_t first_cycle_steps = 1;
  double cycle_mult = 1.0;
  double max_lr = 0.1;
  double min_lr = 0.001;
  int64_t warmup_steps = 0;  // must be < first_cycle_steps (DPPO asserts)
  double gamma = 1.0;
};

class CosineAnnealingWarmupRestarts {
 public:
  explicit CosineAnnealingWarmupRestarts(const CosineWarmupConfig& cfg);  // throws on bad cfg
  double lr() const { return lr_; }  // the current learning rate
  void step();                        // scheduler.step() without an epoch argument

  struct State {
    int64_t step_in_cycle, cycle, cur_cycle_steps, last_epoch;
    double max_lr, lr;
  };
  State state() const { return {step_in_cycle_, cycle_, cur_cycle_steps_, last_epoch_, max_lr_, lr_}; }
  void set_state(const State& s);

 private:
  double compute_lr() const;
  CosineWarmupConfig cfg_;
  int64_t step_in_cycle_ = 0, cycle_ = 0, cur_cycle_steps_ = 0, last_epoch_ = 0;
  double max_lr_ = 0, lr_ = 0;
};

}  // namespace dia::optim
