// DPPO's RunningRewardScaler (util/reward_scaling.py; SPEC 5 "running reward scaling"):
// per-env backward discounted returns ret = r + (1 - first) gamma ret, a running
// mean/variance of all of them (count starts at 1e-4 with mean 0, var 1; the merge divides
// M2 by (count - 1) exactly as DPPO's RunningMeanStd does), and
// reward := clip(r / sqrt(var + 1e-8), -10, 10). DPPO constructs it with its default
// gamma 0.99, not train.gamma; so do we (RewardScaler's gamma argument).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace dia::finetune {

class RunningRewardScaler {
 public:
  explicit RunningRewardScaler(int n_envs = 0, double gamma = 0.99, double clip = 10.0,
                               double epsilon = 1e-8);

  // rewards, firsts: time-major [n_steps x n_envs] (firsts[t, e] = 1 when env e starts an
  // episode at decision t, DPPO's firsts_trajs[:-1]). Updates the statistics with this
  // block's returns, then returns the scaled rewards.
  std::vector<float> operator()(const std::vector<float>& rewards,
                                const std::vector<uint8_t>& firsts, int n_steps);
  // The same into out; with its scratch kept here, no allocation once sized (issue 10).
  void operator()(const std::vector<float>& rewards, const std::vector<uint8_t>& firsts, int n_steps,
                  std::vector<float>& out);

  double var() const { return var_; }
  double mean() const { return mean_; }
  double count() const { return count_; }

  // Exact save/restore (bit patterns of the doubles), for resume.
  struct State {
    double mean, var, count;
    std::vector<double> ret;
  };
  State state() const { return {mean_, var_, count_, ret_}; }
  void set_state(const State& s);

 private:
  int n_envs_;
  double gamma_, clip_, epsilon_;
  double mean_ = 0.0, var_ = 1.0, count_ = 1e-4;
  std::vector<double> ret_;
  std::vector<double> rets_;  // scratch: this block's returns
};

}  // namespace dia::finetune
