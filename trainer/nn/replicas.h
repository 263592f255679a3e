// Fixed column chunks of one batch, each run through its own copy of a network, so that a
// batch can be split over threads with results that do not depend on the thread count
// (issue 10). Chunk c of a batch always goes through replica c and the parameter
// gradients are summed in chunk order, so 1 and 2 threads compute the same bits; the
// split itself (kChunks) is fixed, never derived from the thread count.
#pragma once

#include <algorithm>
#include <stdexcept>
#include <vector>

#include "trainer/nn/layers.h"

namespace dia::nn {

// Every batched phase of the fine-tuning trainer splits its columns into this many chunks.
// Four rather than two so that a second busy core (other processes) unbalances less.
constexpr int kChunks = 4;

// At most about this many columns per chunk, once a batch is wide enough: a narrower
// chunk's activations stay in the caches between a layer's product and its elementwise
// passes (bias, Mish, their backward), which otherwise stream every layer's output through
// memory several times. Measured (issue 10): the PPO step's actor side on Lift's minibatch
// (7,500 decisions x K_ft 10, the 512-wide actor) took 1.32-1.38 s in 4 chunks and
// 1.27-1.28 s in 20 on 2 threads (2.65 -> 2.56 s on one); one thread's forward + backward
// of a 256-wide residual MLP (V_k's, the Q heads' shape) ran at 69 GFLOP/s on 18,750
// columns per call and at 83 on 4,096. Narrower chunks gained little more for the actor
// and cost memory: every chunk's replica holds the network's weights and gradients
// (Lift's actor: 4.6 MB each, 20 replicas).
constexpr int kChunkColumns = 4096;

// The fixed chunk count of a batch of `items` items (decisions) of `cols_per_item` columns
// each: kChunks, or the smallest multiple of kChunks whose chunks have at most about
// kChunkColumns columns (a chunk holds whole items), but never more chunks than items
// rounded up to kChunks. A function of the batch's shape alone, never of the thread count,
// so the results' bits do not depend on it either. Batches of up to kChunks *
// kChunkColumns columns (Avoid's 6,250) keep kChunks chunks.
inline int chunks_for(int items, int cols_per_item) {
  if (items < 1 || cols_per_item < 1) return kChunks;
  const long long cols = static_cast<long long>(items) * cols_per_item;
  const long long per_group = static_cast<long long>(kChunks) * kChunkColumns;
  const long long groups = (cols + per_group - 1) / per_group;
  const long long item_groups = (items + kChunks - 1) / kChunks;
  return kChunks * static_cast<int>(std::max(1LL, std::min(groups, item_groups)));
}

// Chunk c of n items split into n_chunks contiguous ranges whose sizes differ by <= 1.
struct Range {
  int begin = 0, size = 0;
};
inline Range chunk_range(int n, int c, int n_chunks = kChunks) {
  const long long b = static_cast<long long>(n) * c / n_chunks;
  const long long e = static_cast<long long>(n) * (c + 1) / n_chunks;
  return {static_cast<int>(b), static_cast<int>(e - b)};
}

// Float networks only (the trainer's). The master network (chunk 0, the one the optimiser steps)
// and n - 1 copies with their own workspaces and gradient buffers. Not copyable or movable: it
// holds pointers into the copies' storage and into the master's (which must not move either, as for
// AdamW).
template <class Net>
class Replicas {
 public:
  Replicas(Net& master, int n) : master_(&master), master_params_(master.params()) {
    if (n < 1) throw std::invalid_argument("Replicas: need at least one chunk");
    copies_.reserve(static_cast<size_t>(n - 1));
    for (int c = 1; c < n; ++c) copies_.push_back(master);
    for (auto& m : copies_) copy_params_.push_back(m.params());
  }
  Replicas(const Replicas&) = delete;
  Replicas& operator=(const Replicas&) = delete;

  int size() const { return static_cast<int>(copies_.size()) + 1; }
  Net& operator[](int c) { return c == 0 ? *master_ : copies_[static_cast<size_t>(c - 1)]; }

  // copies' weights := master's (after every optimiser step, before the next forward).
  void sync_weights() {
    for (auto& ps : copy_params_)
      for (size_t p = 0; p < ps.size(); ++p)
        std::copy(master_params_[p].value, master_params_[p].value + ps[p].size, ps[p].value);
  }
  // Every replica's gradient buffers to zero (the master's included).
  void zero_grads() {
    zero_grad(master_params_);
    for (auto& ps : copy_params_) zero_grad(ps);
  }
  // master.grad += copy_c.grad for c = 1, 2, ... in that order: a fixed summation order.
  void reduce_grads() {
    for (auto& ps : copy_params_)
      for (size_t p = 0; p < ps.size(); ++p) {
        float* g = master_params_[p].grad;
        const float* s = ps[p].grad;
        for (Eigen::Index i = 0; i < ps[p].size; ++i) g[i] += s[i];
      }
  }

 private:
  Net* master_;
  ParamList<float> master_params_;
  std::vector<Net> copies_;
  std::vector<ParamList<float>> copy_params_;
};

}  // namespace dia::nn
