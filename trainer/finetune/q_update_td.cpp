#include "trainer/finetune/q_update_td.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

#include "trainer/finetune/finetune.h"
#include "trainer/finetune/ppo_math.h"

namespace dia::finetune {

double update_q_td(Critics& critics, const TdBatch& d, const TdOptions& opt, const NextActionSampler& sample,
                   PhiloxStream& rng, int64_t itr, TdWorkspace& ws, TdTrace* trace) {
  const int n = d.n, O = critics.obs_size, A = critics.x_dim, H = static_cast<int>(critics.q.size());
  if (n < 1 || opt.minibatch < 1 || H < 1)
    throw std::invalid_argument("update_q_td: needs decisions, Q heads and a minibatch >= 1");
  if (trace) *trace = TdTrace{};
  ws.dq.resize(static_cast<size_t>(H));
  ws.loss.resize(static_cast<size_t>(H));
  ws.next_act.resize(static_cast<size_t>(n) * A);
  ws.y.resize(static_cast<size_t>(n));
  double loss_sum = 0;
  int n_losses = 0;
  for (int epoch = 0; epoch < opt.epochs; ++epoch) {
    // This epoch's targets: fresh a' at every s_{t+1}, the fixed target heads.
    sample(d.next_obs, n, ws.next_act.data());
    critics.q_of(d.next_obs, ws.next_act.data(), n, true, ws.qnext);
    for (int b = 0; b < n; ++b) {
      const double mask = d.terminated[b] ? 0.0 : 1.0;
      ws.y[b] = static_cast<float>(d.reward_factor * d.rewards[b] + d.gamma * mask * ws.qnext[b]);
      if (!std::isfinite(ws.y[b]))
        throw NonFiniteError("non-finite Q target at iteration " + std::to_string(itr));
    }
    ws.order.resize(static_cast<size_t>(n));
    std::iota(ws.order.begin(), ws.order.end(), 0);  // a fresh permutation each epoch (randperm)
    shuffle_indices(ws.order, rng);
    if (trace) {
      trace->order.push_back(ws.order);
      trace->next_actions.push_back(ws.next_act);
      trace->q_next.push_back(ws.qnext);
      trace->targets.push_back(ws.y);
    }
    // The last minibatch may be partial (m < M): it runs at the full width M, the missing
    // columns copies of its last decision with zero gradient, so the heads' workspaces keep
    // one size (no allocation after the first minibatch).
    const int M = std::min(opt.minibatch, n);
    for (int start = 0; start < n; start += M) {
      const int m = std::min(M, n - start);
      const int* idx = ws.order.data() + start;
      ws.x.resize(O + A, M);
      for (int i = 0; i < M; ++i) {
        const int b = idx[std::min(i, m - 1)];
        std::copy_n(d.obs + static_cast<size_t>(b) * O, O, ws.x.col(i).data());
        std::copy_n(d.actions + static_cast<size_t>(b) * A, A, ws.x.col(i).data() + O);
      }
      auto head = [&](int h) {
        const MatF& q = critics.q[h].forward(ws.x);
        MatF& dq = ws.dq[static_cast<size_t>(h)];
        dq.resize(1, M);
        double l = 0;
        for (int i = 0; i < M; ++i) {
          const double diff = i < m ? static_cast<double>(q(0, i)) - ws.y[idx[i]] : 0.0;
          l += diff * diff;
          dq(0, i) = static_cast<float>(2.0 * diff / m);
        }
        l /= m;
        ws.loss[static_cast<size_t>(h)] = l;
        if (!std::isfinite(l)) return;  // reported below, in head order
        critics.q[h].zero_grad();
        critics.q[h].backward(dq);
        critics.q_opt[h].step();
      };
      critics.for_each_q_head(head);
      for (int h = 0; h < H; ++h) {
        const double l = ws.loss[static_cast<size_t>(h)];
        if (!std::isfinite(l)) throw NonFiniteError("non-finite Q loss at iteration " + std::to_string(itr));
        loss_sum += l;
        ++n_losses;
      }
    }
  }
  critics.update_q_targets(opt.tau);
  return n_losses ? loss_sum / n_losses : 0.0;
}

}  // namespace dia::finetune
