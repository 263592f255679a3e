// The Q ensemble's regression in the authors' recipe (SPEC 6.1 revised; docs/FINETUNE.md,
// "DIA: the two recipes"). Each head regresses the one-step TD target
//
//   y_t = q_scale_reward_factor * r_t + gamma (1 - terminated_t) agg_h Qtarget_h(s_{t+1}, a')
//
// with r_t the RAW chunk reward, s_{t+1} the next observation (the pre-reset one where an
// episode ended) and a' a fresh sample of the current policy at s_{t+1} (exploring
// sampler). The target heads stay fixed for the whole update; one target update
// `target := tau online + (1 - tau) target` follows the last epoch (tau = target_ema_rate,
// 1.0 a hard copy). Every epoch draws a new a' for every decision and a new permutation of
// the decisions, cut into minibatches of q_minibatch_size with the last partial one kept;
// each head's loss is its mean squared error (the authors sum the heads' losses, whose
// parameters are disjoint, so every head takes the gradient of its own).
//
// The authors draw a' per minibatch; here every epoch's a' are drawn for all decisions at
// the epoch's start, in decision order, from the sampler's own stream: the same
// distribution (the actor does not change during the update) in one wide batch.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "runtime/rng.h"
#include "trainer/finetune/critics.h"

namespace dia::finetune {

struct TdBatch {
  int n = 0;                             // decisions
  const float* obs = nullptr;            // [n x obs_size] s_t, normalised
  const float* actions = nullptr;        // [n x x_dim] a_t = x_K, the executed chunk
  const float* next_obs = nullptr;       // [n x obs_size] s_{t+1}
  const float* rewards = nullptr;        // [n] raw chunk rewards
  const uint8_t* terminated = nullptr;   // [n]
  double gamma = 0.99;
  double reward_factor = 1.0;            // dia.q_scale_reward_factor
};

struct TdOptions {
  int epochs = 20;       // dia.q_update_epochs
  int minibatch = 1024;  // dia.q_minibatch_size
  double tau = 1.0;      // dia.target_ema_rate
};

// Writes n normalised action chunks (x_dim floats each) sampled from the current policy at
// the n normalised observations.
using NextActionSampler = std::function<void(const float* next_obs, int n, float* actions)>;

// What one update computed, for the oracle test and the dump (finetune.h
// FinetuneOptions::dump_dir): per epoch the permutation, the sampled a' and the targets y.
struct TdTrace {
  std::vector<std::vector<int>> order;
  std::vector<std::vector<float>> next_actions, q_next, targets;  // q_next = agg_h Qtarget_h(s', a')
};

struct TdWorkspace {
  std::vector<int> order;
  std::vector<float> next_act, qnext, y;
  MatF x;
  std::vector<MatF> dq;
  std::vector<double> loss;
};

// Runs the update on `critics` (its Q heads, their optimisers at their current learning
// rate, the target heads, q_of's aggregation) with `rng` shuffling. Returns the mean over
// minibatches and heads of the heads' mean squared errors. Throws NonFiniteError
// (finetune.h) naming `itr` on a non-finite loss or target, std::invalid_argument on an
// empty batch or minibatch < 1.
double update_q_td(Critics& critics, const TdBatch& batch, const TdOptions& options,
                   const NextActionSampler& sample, PhiloxStream& rng, int64_t itr, TdWorkspace& ws,
                   TdTrace* trace = nullptr);

}  // namespace dia::finetune
