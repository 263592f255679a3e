#include "runtime/kernels_bf16.h"

#include <algorithm>
#include <cmath>

#include "runtime/bf16.h"

namespace dia::kernels {

PackedLinear pack_linear_bf16(const KernelSet& ks, const LinearWeights& w, int col_begin, int cols,
                              bool with_bias) {
  const size_t P = static_cast<size_t>(ks.panel);
  PackedLinear p;
  p.in = cols;
  p.out = w.out;
  p.out_pad = static_cast<int>(round_up(static_cast<size_t>(w.out), P));
  p.kernels = &ks;
  p.bf16 = true;
  const size_t npanel = static_cast<size_t>(p.out_pad) / P;
  const bool pairs = ks.bf16_layout == Bf16Layout::kPairs;
  // kPairs: ceil(cols/2) pairs of two bf16 per row; the pad of an odd cols stays 0.
  const size_t kslots = pairs ? static_cast<size_t>((cols + 1) / 2) * 2 : static_cast<size_t>(cols);
  const size_t panel_size = std::max<size_t>(kslots, 1) * P;
  p.panels_bf16 = AlignedArray<uint16_t>(npanel * panel_size);
  for (size_t pi = 0; pi < npanel; ++pi) {
    uint16_t* panel = p.panels_bf16.data() + pi * panel_size;
    for (size_t r = 0; r < P; ++r) {
      const size_t row = pi * P + r;
      if (row >= static_cast<size_t>(w.out)) continue;
      const float* src = w.weight.data() + row * static_cast<size_t>(w.in) + col_begin;
      for (int k = 0; k < cols; ++k) {
        const size_t kk = static_cast<size_t>(k);
        const size_t at = pairs ? (kk / 2) * 2 * P + r * 2 + kk % 2 : kk * P + r;
        panel[at] = bf16_from_float(src[k]);
      }
    }
  }
  p.bias = AlignedFloats(static_cast<size_t>(p.out_pad));
  if (with_bias)
    for (int r = 0; r < w.out; ++r) p.bias[static_cast<size_t>(r)] = w.bias[static_cast<size_t>(r)];
  return p;
}

namespace {
// Denormal-as-zero / flush-to-zero: a float with a zero exponent field becomes a signed zero.
float ftz(float v) { return std::fpclassify(v) == FP_SUBNORMAL ? std::copysign(0.0f, v) : v; }
}  // namespace

float dpbf16_reference(const float* w, const float* x, int in, float init) {
  float acc = init;
  for (int i = 0; 2 * i < in; ++i) {
    const int k0 = 2 * i, k1 = 2 * i + 1;
    const float w0 = ftz(w[k0]), x0 = ftz(bf16_round(ftz(x[k0])));
    const float w1 = k1 < in ? ftz(w[k1]) : 0.0f;
    const float x1 = k1 < in ? ftz(bf16_round(ftz(x[k1]))) : 0.0f;
    acc = ftz(std::fma(w1, x1, ftz(acc)));
    acc = ftz(std::fma(w0, x0, acc));
  }
  return acc;
}

}  // namespace dia::kernels
