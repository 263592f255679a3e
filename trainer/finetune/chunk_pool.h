// The trainer's thread pool (train.n_threads): runs the fixed column chunks of a batch
// (trainer/nn/replicas.h) on models::ThreadPool, the pool VecEnv uses. Which thread runs
// which chunk never changes a result: every chunk writes only its own outputs, and the
// callers combine chunks in chunk order afterwards.
#pragma once

#include <functional>

#include "models/env.h"

namespace dia::finetune {

class ChunkPool {
 public:
  explicit ChunkPool(int n_threads) : pool_(n_threads) {}
  int num_threads() const { return pool_.num_threads(); }
  // f(i) for i in [0, n). f is passed by reference: a std::function holding a
  // reference_wrapper never allocates, so running a phase does no heap allocation.
  template <class F>
  void run(int n, F& f) {
    const std::function<void(int)> fn = std::ref(f);
    pool_.run(n, fn);
  }

 private:
  models::ThreadPool pool_;
};

}  // namespace dia::finetune
