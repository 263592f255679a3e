#include "trainer/finetune/vk_update.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "trainer/finetune/finetune.h"
#include "trainer/finetune/ppo_math.h"

namespace dia::finetune {

double update_inner_value(Critics& critics, const VkData& d, const VkOptions& opt,
                          std::vector<int>& inds, PhiloxStream& rng, int64_t itr,
                          VkUpdateWorkspace& ws) {
  const int B = d.n_decisions, P = d.positions;
  const int M = std::min(opt.minibatch, B);
  if (M < 1 || static_cast<int>(inds.size()) != B)
    throw std::invalid_argument(
        "update_inner_value: minibatch must be >= 1 and inds must hold every decision");
  const int num_batch = opt.authors ? (B + M - 1) / M : std::max(1, B / M);
  auto& reps = critics.vk_replicas();
  const int C = reps.size();
  ws.chunks.resize(static_cast<size_t>(C));
  double vkl = 0;
  int vkn = 0;
  for (int epoch = 0; epoch < opt.epochs; ++epoch) {
    shuffle_indices(inds, rng);
    for (int mb = 0; mb < num_batch; ++mb) {
      const int* idx = inds.data() + static_cast<size_t>(mb) * M;
      // The authors' last minibatch may be partial (m < M). It is run at the full width M, its
      // missing decisions filled with copies of its last one whose gradient is zero, so the
      // networks' workspaces keep one size (no allocation after the first minibatch).
      const int m = std::min(M, B - mb * M);
      // The gradient of the loss: 2 diff / m (v2, summed over positions) or 2 diff / (m P).
      const double norm = opt.authors ? static_cast<double>(m) * P : static_cast<double>(m);
      ws.diff.resize(static_cast<size_t>(M) * P);
      reps.sync_weights();
      auto task = [&](int c) {
        const nn::Range r = nn::chunk_range(M, c, C);
        auto& ch = ws.chunks[static_cast<size_t>(c)];
        auto& net = reps[c];
        net.zero_grad();
        if (r.size == 0) return;
        const int cols = r.size * P;
        ch.vx.resize(d.x->rows(), cols);
        ch.vo.resize(d.obs->rows(), cols);
        ch.kk.resize(static_cast<size_t>(cols));
        ch.dvk.resize(1, cols);
        for (int i = 0; i < r.size; ++i)
          for (int k = 0; k < P; ++k) {
            const int j = i * P + k, src = idx[std::min(r.begin + i, m - 1)] * P + k;
            ch.vx.col(j) = d.x->col(src);
            ch.vo.col(j) = d.obs->col(src);
            ch.kk[static_cast<size_t>(j)] = k;
          }
        const MatF& v = net.forward(ch.vx, ch.kk, ch.vo);
        for (int i = 0; i < r.size; ++i) {
          const bool real = r.begin + i < m;
          for (int k = 0; k < P; ++k) {
            const int j = i * P + k;
            const double diff =
                real ? v(0, j) - (*d.targets)[static_cast<size_t>(idx[r.begin + i]) * P + k] : 0.0;
            ws.diff[static_cast<size_t>(r.begin) * P + j] = diff;
            ch.dvk(0, j) = static_cast<float>(2.0 * diff / norm);
          }
        }
        net.backward(ch.dvk);
      };
      if (critics.pool) {
        critics.pool->run(C, task);
      } else {
        for (int c = 0; c < C; ++c) task(c);
      }
      double l = 0;  // summed in (i, k) order whatever ran where
      for (const double diff : ws.diff) l += diff * diff;
      l /= norm;
      if (!std::isfinite(l))
        throw NonFiniteError("non-finite V_k loss at iteration " + std::to_string(itr));
      reps.reduce_grads();
      critics.vk_opt.step();
      vkl += l;
      ++vkn;
    }
  }
  return vkl / vkn;
}

}  // namespace dia::finetune
