#include "trainer/finetune/q_update.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

#include "trainer/finetune/advantages.h"
#include "trainer/finetune/finetune.h"
#include "trainer/finetune/ppo_math.h"

namespace dia::finetune {
namespace {

using Ref = QUpdateWorkspace::Ref;

// SPEC 6.1: y_t = r_t + gamma (1 - done_t) next, next = Qbar_target(s_{t+1}, a_{t+1}) or V(s_T).
float td_target(const TdData& d, int b, double next) {
  return static_cast<float>(d.rewards[b] + d.gamma * (d.dones[b] ? 0.0 : 1.0) * next);
}

// td0 targets of the decisions refs[0..n): Qbar_target at the same env's next decision of the
// same block, V(s_T) after the block's last step, nothing after an episode end.
void td0_targets(Critics& critics, const std::vector<TdData>& blocks, const Ref* refs, int n,
                 std::vector<float>& next_obs, std::vector<float>& next_act, std::vector<float>& qnext,
                 std::vector<float>& y) {
  const int O = critics.obs_size, A = critics.x_dim;
  next_obs.resize(static_cast<size_t>(n) * O);
  next_act.resize(static_cast<size_t>(n) * A);
  for (int i = 0; i < n; ++i) {
    const TdData& d = blocks[refs[i].block];
    // For t = T-1 the row is unused (V bootstrap); copying row b keeps the batch dense.
    const int b = refs[i].b, src = (b / d.n_envs == d.n_steps - 1) ? b : b + d.n_envs;
    std::copy_n(d.obs + static_cast<size_t>(src) * O, O, next_obs.begin() + static_cast<size_t>(i) * O);
    std::copy_n(d.actions + static_cast<size_t>(src) * A, A, next_act.begin() + static_cast<size_t>(i) * A);
  }
  critics.q_of(next_obs.data(), next_act.data(), n, true, qnext);
  y.resize(n);
  for (int i = 0; i < n; ++i) {
    const TdData& d = blocks[refs[i].block];
    const int b = refs[i].b, t = b / d.n_envs, e = b % d.n_envs;
    y[i] = td_target(d, b, t == d.n_steps - 1 ? d.last_values[e] : qnext[i]);
  }
}

}  // namespace

double update_q_ensemble(Critics& critics, const std::vector<TdData>& blocks, const QUpdateOptions& opt,
                         PhiloxStream& rng, int64_t itr, QUpdateWorkspace* ws) {
  const int O = critics.obs_size, A = critics.x_dim;
  QUpdateWorkspace local;
  QUpdateWorkspace& w = ws ? *ws : local;
  std::vector<Ref>& all = w.all;
  all.clear();
  for (int k = 0; k < static_cast<int>(blocks.size()); ++k) {
    if (opt.target == QTarget::kGaeReturn && !blocks[k].returns)
      throw std::invalid_argument("update_q_ensemble: dia.q_target gae_return needs every block's returns");
    for (int b = 0; b < blocks[k].size(); ++b) all.push_back({k, b});
  }
  const int D = static_cast<int>(all.size());
  const int M = std::min(opt.minibatch, D);
  if (M < 1) throw std::invalid_argument("update_q_ensemble: minibatch must be >= 1 and the data non-empty");
  const int num_batch = std::max(1, D / M);
  // Targets that stay fixed for the whole update: gae_return always, td0 under the
  // iteration schedule (computed once from the target heads). Indexed like `all`.
  const bool per_step_td0 = opt.target == QTarget::kTd0 && opt.target_update == QTargetUpdate::kStep;
  std::vector<float>&y_fixed = w.y_fixed, &y = w.y, &next_obs = w.next_obs, &next_act = w.next_act;
  if (!per_step_td0) {
    y_fixed.resize(D);
    if (opt.target == QTarget::kGaeReturn) {
      for (int i = 0; i < D; ++i) y_fixed[i] = blocks[all[i].block].returns[all[i].b];
    } else {
      for (int s = 0; s < D; s += 4096) {  // bounded batches for the target heads' forward
        const int n = std::min(4096, D - s);
        td0_targets(critics, blocks, all.data() + s, n, next_obs, next_act, w.qnext, y);
        std::copy(y.begin(), y.end(), y_fixed.begin() + s);
      }
    }
  }
  std::vector<int>& order = w.order;
  order.resize(D);
  std::iota(order.begin(), order.end(), 0);
  std::vector<Ref>& mb_refs = w.mb_refs;
  mb_refs.resize(M);
  MatF& x = w.x;
  x.resize(O + A, M);
  const int H = static_cast<int>(critics.q.size());
  w.dq.resize(static_cast<size_t>(H));
  w.loss.resize(static_cast<size_t>(H));
  for (auto& d : w.dq) d.resize(1, M);
  // The step schedule's Polyak updates run per head inside the head's task (each head's
  // target depends on that head alone). When nothing reads the targets during the update
  // (gae_return, or td0 targets fixed for the iteration) and tau = 1, the per-step updates
  // are one copy of the last online weights: tau x + (1 - tau) y is x exactly for finite y,
  // and a non-finite y gives the same NaN either way. Then the copy is made once at the end,
  // the same bits without ~950 (Avoid) to ~12k (Lift) passes over the heads' parameters.
  const bool step_targets = opt.target_update == QTargetUpdate::kStep;
  const bool copy_once = step_targets && !per_step_td0 && opt.tau == 1.0;
  critics.prepare_q_targets();
  double loss_sum = 0;
  int n_losses = 0;
  for (int epoch = 0; epoch < opt.epochs; ++epoch) {
    shuffle_indices(order, rng);
    for (int mb = 0; mb < num_batch; ++mb) {
      const int* idx = order.data() + static_cast<size_t>(mb) * M;
      for (int i = 0; i < M; ++i) {
        const Ref r = all[idx[i]];
        const TdData& d = blocks[r.block];
        mb_refs[i] = r;
        std::copy_n(d.obs + static_cast<size_t>(r.b) * O, O, x.col(i).data());
        std::copy_n(d.actions + static_cast<size_t>(r.b) * A, A, x.col(i).data() + O);
      }
      if (per_step_td0) td0_targets(critics, blocks, mb_refs.data(), M, next_obs, next_act, w.qnext, y);
      auto head = [&](int h) {
        const MatF& q = critics.q[h].forward(x);
        MatF& dq = w.dq[static_cast<size_t>(h)];
        double l = 0;
        for (int i = 0; i < M; ++i) {
          const double diff = q(0, i) - (per_step_td0 ? y[i] : y_fixed[idx[i]]);
          l += diff * diff;
          dq(0, i) = static_cast<float>(2.0 * diff / M);
        }
        l /= M;
        w.loss[static_cast<size_t>(h)] = l;
        if (!std::isfinite(l)) return;  // reported below, in head order
        critics.q[h].zero_grad();
        critics.q[h].backward(dq);
        critics.q_opt[h].step();
        if (step_targets && !copy_once) critics.update_q_target(h, opt.tau);
      };
      critics.for_each_q_head(head);
      for (int h = 0; h < H; ++h) {
        const double l = w.loss[static_cast<size_t>(h)];
        if (!std::isfinite(l)) throw NonFiniteError("non-finite Q loss at iteration " + std::to_string(itr));
        loss_sum += l;
        ++n_losses;
      }
    }
  }
  if (copy_once || opt.target_update == QTargetUpdate::kIteration) critics.update_q_targets(opt.tau);
  return loss_sum / n_losses;
}

QHealth q_health(const std::vector<float>& qhat, const std::vector<float>& returns) {
  QHealth h;
  // With one inner value per decision, inner_outer_correlation is the Pearson correlation.
  h.return_corr = inner_outer_correlation(returns, qhat);
  const double sd_r = sample_sd(returns);
  h.sd_ratio = sd_r > 0 ? sample_sd(qhat) / sd_r : std::numeric_limits<double>::quiet_NaN();
  return h;
}

}  // namespace dia::finetune
