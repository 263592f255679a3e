#include "trainer/finetune/reward_scaler.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace dia::finetune {

RunningRewardScaler::RunningRewardScaler(int n_envs, double gamma, double clip, double epsilon)
    : n_envs_(n_envs), gamma_(gamma), clip_(clip), epsilon_(epsilon), ret_(n_envs, 0.0) {}

std::vector<float> RunningRewardScaler::operator()(const std::vector<float>& rewards,
                                                   const std::vector<uint8_t>& firsts,
                                                   int n_steps) {
  std::vector<float> out;
  (*this)(rewards, firsts, n_steps, out);
  return out;
}

void RunningRewardScaler::operator()(const std::vector<float>& rewards, const std::vector<uint8_t>& firsts,
                                     int n_steps, std::vector<float>& out) {
  const size_t n = static_cast<size_t>(n_steps) * n_envs_;
  if (rewards.size() != n || firsts.size() != n)
    throw std::invalid_argument("RunningRewardScaler: sizes do not match n_steps x n_envs");
  // backward_discounted_sum, then RunningMeanStd.update over all returns of the block.
  std::vector<double>& rets = rets_;
  rets.resize(n);
  for (int t = 0; t < n_steps; ++t)
    for (int e = 0; e < n_envs_; ++e) {
      const size_t i = static_cast<size_t>(t) * n_envs_ + e;
      ret_[e] = rewards[i] + (firsts[i] ? 0.0 : 1.0) * gamma_ * ret_[e];
      rets[i] = ret_[e];
    }
  double bmean = 0;
  for (double r : rets) bmean += r;
  bmean /= static_cast<double>(n);
  double bvar = 0;
  for (double r : rets) bvar += (r - bmean) * (r - bmean);
  bvar /= static_cast<double>(n);  // np.var
  const double bcount = static_cast<double>(n);
  const double delta = bmean - mean_;
  const double tot = count_ + bcount;
  mean_ = mean_ + delta * bcount / tot;
  const double m2 = var_ * count_ + bvar * bcount + delta * delta * count_ * bcount / tot;
  var_ = m2 / (tot - 1.0);
  count_ = tot;
  out.resize(n);
  const double scale = 1.0 / std::sqrt(var_ + epsilon_);
  for (size_t i = 0; i < n; ++i)
    out[i] = static_cast<float>(std::clamp(rewards[i] * scale, -clip_, clip_));
}

void RunningRewardScaler::set_state(const State& s) {
  if (s.ret.size() != static_cast<size_t>(n_envs_))
    throw std::invalid_argument("RunningRewardScaler: state has a different n_envs");
  mean_ = s.mean;
  var_ = s.var;
  count_ = s.count;
  ret_ = s.ret;
}

}  // namespace dia::finetune
