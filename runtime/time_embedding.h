// DPPO's SinusoidalPosEmb (SPEC 2), the one definition the runtime (runtime/policy.cpp,
// precomputed per t at load) and the trainer (trainer/nn/layers.h, every forward) share:
//   half = dim / 2, f_i = exp(-i ln(10000) / (half - 1)), emb(t) = [sin(t f), cos(t f)].
// Evaluated in double. The order of operations is DPPO's (scale = ln(10000)/(half-1)
// first, then exp(-scale * i)) and must not change: a different but equal-in-real-numbers
// order (e.g. exp(-(i ln 10000)/(half-1))) differs in the last bit for a third of the
// frequencies, and the runtime must reproduce the trainer's embedding exactly.
#pragma once

#include <cmath>

namespace dia {

// Calls store(k, value) for every entry k in [0, dim) of emb(t). dim must be even and
// >= 4 (checked by the checkpoint validator and the trainer's TimeMlp).
template <typename Store>
inline void sinusoidal_embedding(int t, int dim, Store&& store) {
  const int half = dim / 2;
  const double scale = std::log(10000.0) / (half - 1);
  for (int i = 0; i < half; ++i) {
    const double a = static_cast<double>(t) * std::exp(-scale * i);
    store(i, std::sin(a));
    store(half + i, std::cos(a));
  }
}

}  // namespace dia
