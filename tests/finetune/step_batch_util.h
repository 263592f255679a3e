// A random batch of (decision, fine-tuned step) columns for the actor-side tests: M
// decisions x K steps in (decision, k) order, x_k ~ 0.5 N(0, 1), x_{k+1} ~ 0.05 N(0, 1) (near
// the mean of a small random actor, so most log densities are inside the clamp), obs ~
// N(0, 1), t = K - 1 - k. Draws column by column: x, x_next row by row, then obs.
#pragma once

#include "runtime/rng.h"
#include "trainer/finetune/ppo_update.h"

namespace dia::fttest {

inline finetune::StepBatch random_step_batch(int A, int O, int K, int M, PhiloxStream& rng) {
  finetune::StepBatch b;
  b.X.resize(A, M * K);
  b.XN.resize(A, M * K);
  b.OBS.resize(O, M * K);
  b.t.resize(M * K);
  for (int c = 0; c < M * K; ++c) {
    for (int i = 0; i < A; ++i) {
      b.X(i, c) = 0.5f * rng.normal();
      b.XN(i, c) = 0.05f * rng.normal();
    }
    for (int i = 0; i < O; ++i) b.OBS(i, c) = rng.normal();
    b.t[c] = K - 1 - c % K;
  }
  return b;
}

}  // namespace dia::fttest
