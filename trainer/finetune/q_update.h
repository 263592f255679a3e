// The Q-ensemble regression of DIA (SPEC 6.1, revised), and its health figures.
//
// Each head regresses a TD target on (s_t, a_t) over the iteration's decisions (and, with
// dia.q_replay_iterations R > 1, the last R-1 iterations' too), in its own minibatches
// (dia.q_batch_size decisions) for dia.q_update_epochs passes, so that it takes hundreds of
// gradient steps per iteration. Targets (dia.q_target):
// - td0: y_t = r_t + gamma (1 - done_t) Qbar_target(s_{t+1}, a_{t+1}), with the action the
//   rollout took next, and the outer V(s_T) after a block's last decision;
// - gae_return: y_t = R_t = A_out_t + V(s_t), the outer TD(lambda) return (given per block).
// Target heads (dia.q_target_update):
// - step (SPEC 6.1, the default): target := tau online + (1 - tau) target after every
//   gradient step, and each td0 minibatch reads the target heads as they are then. With
//   tau = 1 (the paper's "Q target update rate 1.0") the targets track the online heads;
// - iteration (the first SPEC 6.1, kept as an ablation): the td0 targets are computed once
//   from the target heads, every epoch regresses on them, then one update with tau. Q gets
//   one Bellman backup per iteration (docs/FINETUNE.md, "The Q schedule").
#pragma once

#include <cstdint>
#include <vector>

#include "runtime/rng.h"
#include "trainer/finetune/critics.h"

namespace dia::finetune {

// One iteration's TD data, decision b = t * n_envs + e (time-major, as the rollout buffer).
struct TdData {
  int n_steps = 0, n_envs = 0;
  const float* obs = nullptr;          // [B x obs_size] s_t
  const float* actions = nullptr;      // [B x x_dim] a_t, the executed chunk, normalised
  const float* rewards = nullptr;      // [B] r_t, scaled as the outer GAE sees them
  const uint8_t* dones = nullptr;      // [B] the episode ended at t (no bootstrap)
  const float* last_values = nullptr;  // [n_envs] V(s_T): td0's bootstrap at the block's end
  const float* returns = nullptr;      // [B] R_t: the gae_return targets (unused by td0)
  double gamma = 0.99;
  int size() const { return n_steps * n_envs; }
};

struct QUpdateOptions {
  int epochs = 10;
  int minibatch = 0;  // decisions per minibatch; the last partial one is skipped (as DPPO)
  QTarget target = QTarget::kTd0;
  QTargetUpdate target_update = QTargetUpdate::kStep;
  double tau = 1.0;
};

// The buffers of update_q_ensemble, kept by the caller across calls so that, once sized,
// an update allocates nothing (issue 10).
struct QUpdateWorkspace {
  struct Ref {  // a decision of one block: (block, b)
    int block, b;
  };
  std::vector<Ref> all, mb_refs;
  std::vector<int> order;
  std::vector<float> y_fixed, y, next_obs, next_act, qnext;
  MatF x;
  std::vector<MatF> dq;         // per head
  std::vector<double> loss;     // per head, of the current minibatch
};

// Regresses every head on its targets over all blocks' decisions, shuffled once per epoch
// with `rng` (the heads share the minibatches). The heads are independent networks, so they
// train in parallel on critics.pool when it is set (the same bits as one after the other).
// Returns the mean squared TD error over heads and steps. Throws NonFiniteError
// (finetune.h) on a non-finite loss, naming `itr`, and std::invalid_argument on an empty
// minibatch, no data, or gae_return without returns. ws: reused buffers (optional).
double update_q_ensemble(Critics& critics, const std::vector<TdData>& blocks, const QUpdateOptions& options,
                         PhiloxStream& rng, int64_t itr, QUpdateWorkspace* ws = nullptr);

// SPEC 6.1's health figures over one batch (advantages.h's estimators): corr(Qhat, R)
// (Pearson) and sd(Qhat) / sd(R). NaN where a standard deviation is zero; qhat and returns
// have one entry per decision, at least two.
struct QHealth {
  double return_corr = 0, sd_ratio = 0;
};
QHealth q_health(const std::vector<float>& qhat, const std::vector<float>& returns);

}  // namespace dia::finetune
