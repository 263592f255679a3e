#include "runtime/kernels.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>

#include "runtime/isa.h"

// The SIMD code lives in kernels_avx512.cpp, kernels_avx2.cpp and kernels_generic.cpp
// (one body, runtime/kernels_simd.inc); this file packs weights, dispatches through the
// KernelSet a layer was packed for and holds the scalar kernels every path shares
// (DPPO's rarer activations, layer norm), which are the same code whatever the path.

namespace dia::kernels {

int simd_lanes() { return kernel_set(best_isa()).lanes; }

PackedLinear pack_linear(const KernelSet& ks, const LinearWeights& w, int col_begin, int cols,
                         bool with_bias) {
  const size_t P = static_cast<size_t>(ks.panel);
  PackedLinear p;
  p.in = cols;
  p.out = w.out;
  p.out_pad = static_cast<int>(round_up(static_cast<size_t>(w.out), P));
  p.kernels = &ks;
  const size_t npanel = static_cast<size_t>(p.out_pad) / P;
  p.panels = AlignedFloats(npanel * static_cast<size_t>(std::max(cols, 1)) * P);
  p.bias = AlignedFloats(static_cast<size_t>(p.out_pad));
  for (size_t pi = 0; pi < npanel; ++pi) {
    float* panel = p.panels.data() + pi * static_cast<size_t>(cols) * P;
    for (size_t r = 0; r < P; ++r) {
      const size_t row = pi * P + r;
      if (row >= static_cast<size_t>(w.out)) continue;
      const float* src = w.weight.data() + row * static_cast<size_t>(w.in) + col_begin;
      for (int k = 0; k < cols; ++k) panel[static_cast<size_t>(k) * P + r] = src[k];
    }
  }
  if (with_bias)
    for (int r = 0; r < w.out; ++r) p.bias[static_cast<size_t>(r)] = w.bias[static_cast<size_t>(r)];
  return p;
}

void linear(const PackedLinear& w, size_t n, const float* x, size_t ldx, float* y, size_t ldy,
            const float* init_shared, const float* init_sample, size_t ldi) {
  if (w.bf16) {
    w.kernels->linear_bf16(w.panels_bf16.data(), w.in, w.out_pad, n, x, ldx, y, ldy, init_shared,
                           init_sample, ldi);
    return;
  }
  w.kernels->linear(w.panels.data(), w.in, w.out_pad, n, x, ldx, y, ldy, init_shared, init_sample,
                    ldi);
}

namespace {

// torch.nn's definitions, in float as torch computes them on the CPU.
inline float scalar_act(Activation act, float x) {
  switch (act) {
    case Activation::kELU:
      return x > 0.0f ? x : std::expm1(x);
    case Activation::kGELU:
      return 0.5f * x * (1.0f + std::erf(x * 0.70710678118654752f));
    case Activation::kTanh:
      return std::tanh(x);
    case Activation::kSoftplus:
      return x > 20.0f ? x : std::log1p(std::exp(x));
    case Activation::kMish:
    case Activation::kReLU:
      break;
  }
  return x;  // not reached: Mish and ReLU take the SIMD paths
}

}  // namespace

void activate(const KernelSet& ks, Activation act, float* data, size_t count) {
  activate_copy(ks, act, data, data, count);
}

void activate_copy(const KernelSet& ks, Activation act, const float* src, float* dst,
                   size_t count) {
  switch (act) {
    case Activation::kMish:
      ks.mish(src, dst, count);
      return;
    case Activation::kReLU:
      ks.relu(src, dst, count);
      return;
    default:
      for (size_t i = 0; i < count; ++i) dst[i] = scalar_act(act, src[i]);
      return;
  }
}

void layer_norm(const float* weight, const float* bias, float eps, int width, size_t n,
                const float* src, float* dst, size_t ld) {
  const size_t w = static_cast<size_t>(width);
  for (size_t j = 0; j < n; ++j) {
    const float* x = src + j * ld;
    float* y = dst + j * ld;
    double sum = 0.0;
    for (size_t i = 0; i < w; ++i) sum += x[i];
    const double mean = sum / static_cast<double>(w);
    double sq = 0.0;
    for (size_t i = 0; i < w; ++i) {
      const double d = x[i] - mean;
      sq += d * d;
    }
    const double inv = 1.0 / std::sqrt(sq / static_cast<double>(w) + static_cast<double>(eps));
    for (size_t i = 0; i < w; ++i)
      y[i] = static_cast<float>((x[i] - mean) * inv) * weight[i] + bias[i];
  }
}

float mish_kernel_scalar(const KernelSet& ks, float x) {
  alignas(kAlignment) float buf[kMaxLanes];
  for (int i = 0; i < kMaxLanes; ++i) buf[i] = x;
  ks.mish(buf, buf, static_cast<size_t>(ks.lanes));
  return buf[0];
}

float mish_kernel_scalar(float x) { return mish_kernel_scalar(kernel_set(best_isa()), x); }

}  // namespace dia::kernels
