#include "trainer/optim/scheduler.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace dia::optim {

CosineAnnealingWarmupRestarts::CosineAnnealingWarmupRestarts(const CosineWarmupConfig& cfg) : cfg_(cfg) {
  if (cfg.first_cycle_steps < 1)
    throw std::invalid_argument("lr_scheduler.first_cycle_steps must be >= 1, got " +
                                std::to_string(cfg.first_cycle_steps));
  if (cfg.warmup_steps < 0 || cfg.warmup_steps >= cfg.first_cycle_steps)
    throw std::invalid_argument("lr_scheduler.warmup_steps must be in [0, first_cycle_steps), got " +
                                std::to_string(cfg.warmup_steps));
  if (!(cfg.cycle_mult > 0.0)) throw std::invalid_argument("lr_scheduler.cycle_mult must be > 0");
  // torch's _LRScheduler.__init__ performs one step() (step_in_cycle -1 -> 0, last_epoch 0),
  // then DPPO's init_lr() overwrites the rate with min_lr and makes min_lr the base.
  step_in_cycle_ = 0;
  cycle_ = 0;
  cur_cycle_steps_ = cfg.first_cycle_steps;
  last_epoch_ = 0;
  max_lr_ = cfg.max_lr;
  lr_ = cfg.min_lr;
}

double CosineAnnealingWarmupRestarts::compute_lr() const {
  const double base = cfg_.min_lr;
  if (step_in_cycle_ < cfg_.warmup_steps)
    return (max_lr_ - base) * static_cast<double>(step_in_cycle_) / static_cast<double>(cfg_.warmup_steps) + base;
  return base + (max_lr_ - base) *
                    (1.0 + std::cos(M_PI * static_cast<double>(step_in_cycle_ - cfg_.warmup_steps) /
                                    static_cast<double>(cur_cycle_steps_ - cfg_.warmup_steps))) /
                    2.0;
}

void CosineAnnealingWarmupRestarts::step() {
  ++step_in_cycle_;
  if (step_in_cycle_ >= cur_cycle_steps_) {
    ++cycle_;
    step_in_cycle_ -= cur_cycle_steps_;
    cur_cycle_steps_ =
        static_cast<int64_t>(static_cast<double>(cur_cycle_steps_ - cfg_.warmup_steps) * cfg_.cycle_mult) +
        cfg_.warmup_steps;
  }
  max_lr_ = cfg_.max_lr * std::pow(cfg_.gamma, static_cast<double>(cycle_));
  ++last_epoch_;
  lr_ = compute_lr();
}

void CosineAnnealingWarmupRestarts::set_state(const State& s) {
  if (s.cur_cycle_steps <= cfg_.warmup_steps || s.step_in_cycle < 0 || s.cycle < 0)
    throw std::invalid_argument("CosineAnnealingWarmupRestarts::set_state: inconsistent state");
  step_in_cycle_ = s.step_in_cycle;
  cycle_ = s.cycle;
  cur_cycle_steps_ = s.cur_cycle_steps;
  last_epoch_ = s.last_epoch;
  max_lr_ = s.max_lr;
  lr_ = s.lr;
}

}  // namespace dia::optim
