// The inner value's regression (SPEC 6.2) on one iteration's chains: V_k(s_t, x_{t,k}, k)
// toward its targets. The loss is the authors' mean squared error over every (decision,
// position) column of a minibatch, or v2's mean over decisions of the sum over positions. Each minibatch of decisions is split into fixed chunks of whole decisions
// (nn::chunks_for: kChunks, more for wide minibatches), chunk c through V_k's replica c on
// the trainer's threads, the chunks' gradients summed in chunk order: the same bits for any
// thread count (issue 10).
#pragma once

#include <cstdint>
#include <vector>

#include "runtime/rng.h"
#include "trainer/finetune/critics.h"

namespace dia::finetune {

// Columns b * positions + k (decision b, position k) of the iteration's V_k inputs.
struct VkData {
  int n_decisions = 0, positions = 0;
  const MatF* obs = nullptr;                    // [O x B*P]
  const MatF* x = nullptr;                      // [A x B*P] x_{t,k}
  const std::vector<float>* targets = nullptr;  // [B*P]
};

// Buffers kept across calls (no allocation once sized).
struct VkUpdateWorkspace {
  struct Chunk {
    MatF vx, vo, dvk;
    std::vector<int> kk;
  };
  std::vector<Chunk> chunks;
  std::vector<double> diff;  // per column of the minibatch, (i, k) order
};

struct VkOptions {
  int epochs = 10;
  int minibatch = 1024;  // decisions per minibatch
  // The authors' recipe: keep the last partial minibatch, and average the squared error over
  // positions too. v2: skip it (as the PPO update) and sum over positions.
  bool authors = true;
};

// options.epochs over minibatches of decisions, `inds` (every decision) shuffled in place
// with rng once per epoch. Returns the mean loss over minibatches; throws NonFiniteError
// (finetune.h) naming itr.
double update_inner_value(Critics& critics, const VkData& data, const VkOptions& options,
                          std::vector<int>& inds, PhiloxStream& rng, int64_t itr,
                          VkUpdateWorkspace& ws);

}  // namespace dia::finetune
