#include "trainer/finetune/q_update.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "trainer/finetune/finetune.h"
#include "trainer/finetune/ppo_math.h"

namespace dia::finetune {
namespace {

// SPEC 6.1: y_t = r_t + gamma (1 - done_t) next, next = Qbar_target(s_{t+1}, a_{t+1}) or V(s_T).
float td_target(const TdData& d, int b, double next) {
  return static_cast<float>(d.rewards[b] + d.gamma * (d.dones[b] ? 0.0 : 1.0) * next);
}

// Per-step schedule: y_b for the decisions in idx[0..n): Qbar_target at the same env's next
// decision, V(s_T) after the last step, nothing after an episode end.
void td_targets(Critics& critics, const TdData& d, const int* idx, int n, std::vector<float>& y) {
  const int N = d.n_envs, T = d.n_steps, O = critics.obs_size, A = critics.x_dim;
  std::vector<float> next_obs(static_cast<size_t>(n) * O), next_act(static_cast<size_t>(n) * A);
  for (int i = 0; i < n; ++i) {
    // For t = T-1 the row is unused (V bootstrap); copying row b keeps the batch dense.
    const int b = idx[i], src = (b / N == T - 1) ? b : b + N;
    std::copy(d.obs + static_cast<size_t>(src) * O, d.obs + static_cast<size_t>(src + 1) * O, next_obs.begin() + static_cast<size_t>(i) * O);
    std::copy(d.actions + static_cast<size_t>(src) * A, d.actions + static_cast<size_t>(src + 1) * A, next_act.begin() + static_cast<size_t>(i) * A);
  }
  const auto qnext = critics.q_of(next_obs.data(), next_act.data(), n, true);
  y.resize(n);
  for (int i = 0; i < n; ++i) {
    const int b = idx[i], t = b / N, e = b % N;
    const double next = (t == T - 1) ? d.last_values[e] : qnext[i];
    y[i] = td_target(d, b, next);
  }
}

}  // namespace

double update_q_ensemble(Critics& critics, const TdData& d, const QUpdateOptions& opt,
                         std::vector<int>& inds, PhiloxStream& rng, int64_t itr) {
  const int B = d.n_steps * d.n_envs, O = critics.obs_size, A = critics.x_dim;
  const int M = std::min(opt.minibatch, B);
  if (M < 1 || static_cast<int>(inds.size()) != B)
    throw std::invalid_argument("update_q_ensemble: minibatch must be >= 1 and inds must hold every decision");
  const int num_batch = std::max(1, B / M);
  const bool per_step = opt.target_update == QTargetUpdate::kStep;

  std::vector<float> y_all;  // iteration schedule: every decision's target, fixed
  if (!per_step) {
    // Qbar_target over the whole batch in buffer order; decision b reads b + N.
    const auto qnext = critics.q_of(d.obs, d.actions, B, true);
    y_all.resize(B);
    for (int b = 0; b < B; ++b) {
      const int t = b / d.n_envs, e = b % d.n_envs;
      const double next = (t == d.n_steps - 1) ? d.last_values[e] : qnext[b + d.n_envs];
      y_all[b] = td_target(d, b, next);
    }
  }
  MatF x(O + A, M), dq(1, M);
  std::vector<float> y;
  double loss_sum = 0;
  int n_losses = 0;
  for (int epoch = 0; epoch < opt.epochs; ++epoch) {
    shuffle_indices(inds, rng);
    for (int mb = 0; mb < num_batch; ++mb) {
      const int* idx = inds.data() + static_cast<size_t>(mb) * M;
      if (per_step) td_targets(critics, d, idx, M, y);
      for (int i = 0; i < M; ++i) {
        std::copy(d.obs + static_cast<size_t>(idx[i]) * O, d.obs + static_cast<size_t>(idx[i] + 1) * O, x.col(i).data());
        std::copy(d.actions + static_cast<size_t>(idx[i]) * A, d.actions + static_cast<size_t>(idx[i] + 1) * A, x.col(i).data() + O);
      }
      for (size_t h = 0; h < critics.q.size(); ++h) {
        const MatF& q = critics.q[h].forward(x);
        double l = 0;
        for (int i = 0; i < M; ++i) {
          const double diff = q(0, i) - (per_step ? y[i] : y_all[idx[i]]);
          l += diff * diff;
          dq(0, i) = static_cast<float>(2.0 * diff / M);
        }
        l /= M;
        if (!std::isfinite(l)) throw NonFiniteError("non-finite Q loss at iteration " + std::to_string(itr));
        critics.q[h].zero_grad();
        critics.q[h].backward(dq);
        critics.q_opt[h].step();
        loss_sum += l;
        ++n_losses;
      }
      if (per_step) critics.update_q_targets(opt.tau);
    }
  }
  if (!per_step) critics.update_q_targets(opt.tau);
  return loss_sum / n_losses;
}

}  // namespace dia::finetune
