#include "runtime/kernels.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <new>
#include <utility>

#if defined(__AVX2__) || defined(__AVX512F__)
#include <immintrin.h>
#endif
#if defined(__AVX512F__) && defined(__GNUC__) && !defined(__clang__)
// GCC 12's AVX-512 intrinsics pass _mm512_undefined_ps() as the unused merge source of
// unmasked operations, which -Wmaybe-uninitialized reports once they are inlined (a known
// false positive); nothing in this file reads an uninitialised value.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif

namespace dia::kernels {

int simd_lanes() { return kLanes; }

AlignedFloats::AlignedFloats(size_t n) : size_(n) {
  const size_t bytes = round_up(std::max<size_t>(n, 1) * sizeof(float), kAlignment);
  float* p = static_cast<float*>(::operator new(bytes, std::align_val_t(kAlignment)));
  std::memset(p, 0, bytes);
  data_.reset(p);
}

void AlignedFloats::Free::operator()(float* p) const {
  ::operator delete(p, std::align_val_t(kAlignment));
}

PackedLinear pack_linear(const LinearWeights& w, int col_begin, int cols, bool with_bias) {
  PackedLinear p;
  p.in = cols;
  p.out = w.out;
  p.out_pad = static_cast<int>(round_up(static_cast<size_t>(w.out), kPanel));
  const size_t npanel = static_cast<size_t>(p.out_pad) / kPanel;
  p.panels = AlignedFloats(npanel * static_cast<size_t>(std::max(cols, 1)) * kPanel);
  p.bias = AlignedFloats(static_cast<size_t>(p.out_pad));
  for (size_t pi = 0; pi < npanel; ++pi) {
    float* panel = p.panels.data() + pi * static_cast<size_t>(cols) * kPanel;
    for (int r = 0; r < kPanel; ++r) {
      const size_t row = pi * kPanel + r;
      if (row >= static_cast<size_t>(w.out)) continue;
      const float* src = w.weight.data() + row * static_cast<size_t>(w.in) + col_begin;
      for (int k = 0; k < cols; ++k) panel[static_cast<size_t>(k) * kPanel + r] = src[k];
    }
  }
  if (with_bias)
    for (int r = 0; r < w.out; ++r) p.bias[static_cast<size_t>(r)] = w.bias[static_cast<size_t>(r)];
  return p;
}

// ---- SIMD abstraction: the same operation sequence for every width --------------------
namespace {

#if defined(__AVX512F__)
using V = __m512;
using VI = __m512i;
inline V vload(const float* p) { return _mm512_load_ps(p); }
inline void vstore(float* p, V v) { _mm512_store_ps(p, v); }
inline V vset1(float x) { return _mm512_set1_ps(x); }
inline V vadd(V a, V b) { return _mm512_add_ps(a, b); }
inline V vsub(V a, V b) { return _mm512_sub_ps(a, b); }
inline V vmul(V a, V b) { return _mm512_mul_ps(a, b); }
inline V vdiv(V a, V b) { return _mm512_div_ps(a, b); }
inline V vfma(V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); }
inline V vmin(V a, V b) { return _mm512_min_ps(a, b); }
inline V vmax(V a, V b) { return _mm512_max_ps(a, b); }
inline V vround(V a) { return _mm512_roundscale_ps(a, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC); }
inline V vpow2i(V n) {  // 2^n for integral n in [-126, 127]
  VI i = _mm512_cvtps_epi32(n);
  i = _mm512_slli_epi32(_mm512_add_epi32(i, _mm512_set1_epi32(127)), 23);
  return _mm512_castsi512_ps(i);
}
#elif defined(__AVX2__) && defined(__FMA__)
using V = __m256;
using VI = __m256i;
inline V vload(const float* p) { return _mm256_load_ps(p); }
inline void vstore(float* p, V v) { _mm256_store_ps(p, v); }
inline V vset1(float x) { return _mm256_set1_ps(x); }
inline V vadd(V a, V b) { return _mm256_add_ps(a, b); }
inline V vsub(V a, V b) { return _mm256_sub_ps(a, b); }
inline V vmul(V a, V b) { return _mm256_mul_ps(a, b); }
inline V vdiv(V a, V b) { return _mm256_div_ps(a, b); }
inline V vfma(V a, V b, V c) { return _mm256_fmadd_ps(a, b, c); }
inline V vmin(V a, V b) { return _mm256_min_ps(a, b); }
inline V vmax(V a, V b) { return _mm256_max_ps(a, b); }
inline V vround(V a) { return _mm256_round_ps(a, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC); }
inline V vpow2i(V n) {
  VI i = _mm256_cvtps_epi32(n);
  i = _mm256_slli_epi32(_mm256_add_epi32(i, _mm256_set1_epi32(127)), 23);
  return _mm256_castsi256_ps(i);
}
#else
using V = float;
inline V vload(const float* p) { return *p; }
inline void vstore(float* p, V v) { *p = v; }
inline V vset1(float x) { return x; }
inline V vadd(V a, V b) { return a + b; }
inline V vsub(V a, V b) { return a - b; }
inline V vmul(V a, V b) { return a * b; }
inline V vdiv(V a, V b) { return a / b; }
inline V vfma(V a, V b, V c) { return __builtin_fmaf(a, b, c); }
inline V vmin(V a, V b) { return a < b ? a : b; }
inline V vmax(V a, V b) { return a > b ? a : b; }
inline V vround(V a) { return __builtin_nearbyintf(a); }
inline V vpow2i(V n) {
  const int32_t i = (static_cast<int32_t>(n) + 127) << 23;
  float f;
  std::memcpy(&f, &i, sizeof f);
  return f;
}
#endif

// Cephes-style expf: x = n ln2 + r, |r| <= ln2/2, exp(r) by a degree-5 polynomial, then
// scaled by 2^n. Inputs are clamped to [-87.3, 88.3] (the float range).
inline V vexp(V x) {
  x = vmin(vmax(x, vset1(-87.3f)), vset1(88.3f));
  const V n = vround(vmul(x, vset1(1.44269504088896341f)));
  V r = vfma(n, vset1(-0.693359375f), x);
  r = vfma(n, vset1(2.12194440e-4f), r);
  V p = vset1(1.9875691500e-4f);
  p = vfma(p, r, vset1(1.3981999507e-3f));
  p = vfma(p, r, vset1(8.3334519073e-3f));
  p = vfma(p, r, vset1(4.1665795894e-2f));
  p = vfma(p, r, vset1(1.6666665459e-1f));
  p = vfma(p, r, vset1(5.0000001201e-1f));
  p = vfma(p, vmul(r, r), vadd(r, vset1(1.0f)));
  return vmul(p, vpow2i(n));
}

inline V vmish(V x) {
  const V e = vexp(vmin(x, vset1(20.0f)));
  const V num = vmul(e, vadd(e, vset1(2.0f)));
  return vmul(x, vdiv(num, vadd(num, vset1(2.0f))));
}

inline V vrelu(V x) { return vmax(x, vset1(0.0f)); }

// One panel (kPanel rows = 2 vectors) x C columns.
template <int C>
inline void tile(const float* panel, int in, const float* const* xs, float* const* ys,
                 const float* init_shared, const float* const* inits) {
  V a0[C], a1[C];
  for (int c = 0; c < C; ++c) {
    V i0 = vset1(0.0f), i1 = vset1(0.0f);
    if (inits[c]) {
      i0 = vload(inits[c]);
      i1 = vload(inits[c] + kLanes);
    }
    if (init_shared) {
      i0 = vadd(i0, vload(init_shared));
      i1 = vadd(i1, vload(init_shared + kLanes));
    }
    a0[c] = i0;
    a1[c] = i1;
  }
  for (int k = 0; k < in; ++k) {
    const V w0 = vload(panel + static_cast<size_t>(k) * kPanel);
    const V w1 = vload(panel + static_cast<size_t>(k) * kPanel + kLanes);
    for (int c = 0; c < C; ++c) {
      const V xb = vset1(xs[c][k]);
      a0[c] = vfma(w0, xb, a0[c]);
      a1[c] = vfma(w1, xb, a1[c]);
    }
  }
  for (int c = 0; c < C; ++c) {
    vstore(ys[c], a0[c]);
    vstore(ys[c] + kLanes, a1[c]);
  }
}

// NP panels x 1 column: the batch-1 (matrix-vector) case, with 2*NP independent
// accumulator chains so the FMA latency does not bound the weight stream.
template <int NP>
inline void multipanel(const float* panel0, size_t panel_stride, int in, const float* x, float* y,
                       const float* init_shared, const float* init) {
  V a[NP][2];
  for (int p = 0; p < NP; ++p) {
    V i0 = vset1(0.0f), i1 = vset1(0.0f);
    if (init) {
      i0 = vload(init + p * kPanel);
      i1 = vload(init + p * kPanel + kLanes);
    }
    if (init_shared) {
      i0 = vadd(i0, vload(init_shared + p * kPanel));
      i1 = vadd(i1, vload(init_shared + p * kPanel + kLanes));
    }
    a[p][0] = i0;
    a[p][1] = i1;
  }
  for (int k = 0; k < in; ++k) {
    const V xb = vset1(x[k]);
    for (int p = 0; p < NP; ++p) {
      const float* w = panel0 + p * panel_stride + static_cast<size_t>(k) * kPanel;
      a[p][0] = vfma(vload(w), xb, a[p][0]);
      a[p][1] = vfma(vload(w + kLanes), xb, a[p][1]);
    }
  }
  for (int p = 0; p < NP; ++p) {
    vstore(y + p * kPanel, a[p][0]);
    vstore(y + p * kPanel + kLanes, a[p][1]);
  }
}

#if defined(__AVX512F__)
constexpr int kTileCols = 12;  // 24 accumulators of 32 registers
#else
constexpr int kTileCols = 6;  // 12 accumulators of 16 registers
#endif
constexpr int kMultiPanels = 4;

template <int C>
void run_tile(const float* panel, int in, size_t j0, size_t row0, const float* x, size_t ldx,
              float* y, size_t ldy, const float* init_shared, const float* init_sample,
              size_t ldi) {
  const float* xs[C];
  float* ys[C];
  const float* inits[C];
  for (int c = 0; c < C; ++c) {
    xs[c] = x + (j0 + c) * ldx;
    ys[c] = y + (j0 + c) * ldy + row0;
    inits[c] = init_sample ? init_sample + (j0 + c) * ldi + row0 : nullptr;
  }
  tile<C>(panel, in, xs, ys, init_shared ? init_shared + row0 : nullptr, inits);
}

using TileFn = void (*)(const float*, int, size_t, size_t, const float*, size_t, float*, size_t,
                        const float*, const float*, size_t);

template <int... Cs>
constexpr auto make_tile_table(std::integer_sequence<int, Cs...>) {
  return std::array<TileFn, sizeof...(Cs)>{&run_tile<Cs + 1>...};
}

}  // namespace

void linear(const PackedLinear& w, size_t n, const float* x, size_t ldx, float* y, size_t ldy,
            const float* init_shared, const float* init_sample, size_t ldi) {
  const size_t npanel = static_cast<size_t>(w.out_pad) / kPanel;
  const size_t panel_stride = static_cast<size_t>(w.in) * kPanel;
  const float* panels = w.panels.data();
  if (n == 1) {
    size_t p = 0;
    for (; p + kMultiPanels <= npanel; p += kMultiPanels) {
      const size_t row0 = p * kPanel;
      multipanel<kMultiPanels>(panels + p * panel_stride, panel_stride, w.in, x, y + row0,
                               init_shared ? init_shared + row0 : nullptr,
                               init_sample ? init_sample + row0 : nullptr);
    }
    for (; p < npanel; ++p) {
      const size_t row0 = p * kPanel;
      multipanel<1>(panels + p * panel_stride, panel_stride, w.in, x, y + row0,
                    init_shared ? init_shared + row0 : nullptr,
                    init_sample ? init_sample + row0 : nullptr);
    }
    return;
  }
  static constexpr auto kTiles = make_tile_table(std::make_integer_sequence<int, kTileCols>{});
  // Panel-outer: a panel (in x kPanel floats) stays in L1/L2 while every column block
  // of the batch passes over it.
  for (size_t p = 0; p < npanel; ++p) {
    const float* panel = panels + p * panel_stride;
    const size_t row0 = p * kPanel;
    size_t j = 0;
    for (; j + kTileCols <= n; j += kTileCols)
      run_tile<kTileCols>(panel, w.in, j, row0, x, ldx, y, ldy, init_shared, init_sample, ldi);
    if (j < n) kTiles[n - j - 1](panel, w.in, j, row0, x, ldx, y, ldy, init_shared, init_sample, ldi);
  }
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

void activate(Activation act, float* data, size_t count) { activate_copy(act, data, data, count); }

void activate_copy(Activation act, const float* src, float* dst, size_t count) {
  switch (act) {
    case Activation::kMish:
      for (size_t i = 0; i < count; i += kLanes) vstore(dst + i, vmish(vload(src + i)));
      return;
    case Activation::kReLU:
      for (size_t i = 0; i < count; i += kLanes) vstore(dst + i, vrelu(vload(src + i)));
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

float mish_kernel_scalar(float x) {
  alignas(kAlignment) float buf[kLanes];
  for (int i = 0; i < kLanes; ++i) buf[i] = x;
  activate(Activation::kMish, buf, kLanes);
  return buf[0];
}

}  // namespace dia::kernels
