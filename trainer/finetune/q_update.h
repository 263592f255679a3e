// The Q-ensemble regression of DIA (SPEC 6.1), on one iteration's decisions.
//
// Two schedules for the target heads (dia.q_target_update):
// - iteration (SPEC 6.1, the default): the TD targets y_t are computed once from the target
//   heads, every epoch regresses on them, then q_target := tau q + (1 - tau) q_target. Q gets
//   one Bellman backup per iteration.
// - step (DPPO's Q-learning agents, e.g. its RLPD/IBRL fine-tuning): each minibatch's targets
//   are recomputed from the current target heads, and the soft update with tau follows every
//   gradient step. With tau = 1 the targets track the online heads, so one iteration gives
//   as many backups as it has gradient steps. docs/FINETUNE.md explains why this exists.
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
  const float* last_values = nullptr;  // [n_envs] V(s_T): bootstrap at the iteration's end
  double gamma = 0.99;
};

struct QUpdateOptions {
  int epochs = 10;
  int minibatch = 0;  // decisions per minibatch; the last partial one is skipped (as DPPO)
  QTargetUpdate target_update = QTargetUpdate::kIteration;
  double tau = 1.0;
};

// Regresses every head on y_t = r_t + gamma (1 - done_t) Qbar_target(s_{t+1}, a_{t+1})
// (V(s_T) after the last step). `inds` is the caller's permutation, shuffled in place with
// `rng` once per epoch. Returns the mean squared TD error over heads and steps. Throws
// NonFiniteError (finetune.h) on a non-finite loss, naming `itr`.
double update_q_ensemble(Critics& critics, const TdData& data, const QUpdateOptions& options,
                         std::vector<int>& inds, PhiloxStream& rng, int64_t itr);

}  // namespace dia::finetune
