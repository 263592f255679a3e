// The AVX-512 + AVX512_BF16 kernel path (issue 13 item 3). Compiled with -mavx512f
// -mavx512bf16 -mfma (runtime/CMakeLists.txt); run only when runtime/isa.cpp has seen both
// in CPUID. Its fp32 kernels are the AVX-512 path's (the same kernels_simd.inc body and
// width, so the same bits); only linear_bf16 differs: VDPBF16PS dot products on weights
// packed as k-pairs (Bf16Layout::kPairs), which also need the activations in bf16. Only
// <immintrin.h> and kernel_set.h may be included here (runtime/kernel_set.h says why).
//
// Arithmetic of linear_bf16 here (docs/RUNTIME.md "bf16 weights"): each Linear input x is
// rounded to bf16 by VCVTNE2PS2BF16 (nearest even), zero-padded to an even length, and
// every output element is   acc = init;  for i = 0 .. ceil(in/2)-1: acc = dpbf16(acc,
// (W[2i], W[2i+1]), (x[2i], x[2i+1]))   - one fixed order per element whatever the batch,
// tile or position, so a sample's bits do not depend on the batch (as on every path).
#include <immintrin.h>

#include "runtime/kernel_set.h"

#if !defined(__AVX512F__) || !defined(__AVX512BF16__) || !defined(__FMA__)
#error "kernels_avx512bf16.cpp must be compiled with -mavx512f -mavx512bf16 -mfma"
#endif
#if defined(__GNUC__) && !defined(__clang__)
// As kernels_avx512.cpp: GCC 12's -Wmaybe-uninitialized false positive on
// _mm512_undefined_ps() inside unmasked intrinsics.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
// kernels_simd.inc's emulated linear_bf16_impl is not this path's (it packs k-pairs).
#pragma GCC diagnostic ignored "-Wunused-function"

namespace dia::kernels {
namespace {

#include "runtime/kernels_avx512_ops.inc"
#include "runtime/kernels_simd.inc"

// ---- VDPBF16PS on k-pairs -------------------------------------------------------------
// A panel is [ceil(in/2)][kPanel][2] bf16: for pair i, 32 rows x (W[r][2i], W[r][2i+1]),
// i.e. two 64-byte vectors of 16 rows each. x is converted 32 floats (16 pairs) at a time
// into a small buffer of 32-bit pairs that the inner loop broadcasts.
constexpr int kBlockPairs = 16;

// pairs[j] = (bf16(x[2j]), bf16(x[2j+1])) for the pairs of block b (x[in..] read as 0).
inline void convert_block(const float* x, int in, int b, unsigned int* pairs) {
  const int f0 = b * 2 * kBlockPairs;
  const int rem = in - f0;  // floats left, > 0
  const __mmask16 mlo = rem >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << rem) - 1u);
  const __mmask16 mhi = rem >= 32   ? __mmask16(0xFFFF)
                        : rem <= 16 ? __mmask16(0)
                                    : __mmask16((1u << (rem - 16)) - 1u);
  const V lo = _mm512_maskz_loadu_ps(mlo, x + f0);
  const V hi = _mm512_maskz_loadu_ps(mhi, x + f0 + 16);
  // Element e of the result is bf16(lo[e]) for e < 16, bf16(hi[e-16]) after: 32-bit lane j
  // holds x[2j] in its low half and x[2j+1] in its high half, as the weights' pairs.
  const __m512bh h = _mm512_cvtne2ps_pbh(hi, lo);
  _mm512_storeu_si512(reinterpret_cast<void*>(pairs), reinterpret_cast<const __m512i&>(h));
}

inline __m512bh bcast(unsigned int pair) {
  const __m512i v = _mm512_set1_epi32(static_cast<int>(pair));
  return reinterpret_cast<const __m512bh&>(v);
}
inline __m512bh wpair(const unsigned short* p) {
  const __m512i v = _mm512_loadu_si512(reinterpret_cast<const void*>(p));
  return reinterpret_cast<const __m512bh&>(v);
}

template <int C>
inline void dp_tile(const unsigned short* panel, int in, const float* const* xs, float* const* ys,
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
  const int npairs = (in + 1) / 2;
  alignas(64) unsigned int xp[C][kBlockPairs];
  for (int b = 0; b * kBlockPairs < npairs; ++b) {
    for (int c = 0; c < C; ++c) convert_block(xs[c], in, b, xp[c]);
    const int j1 = npairs - b * kBlockPairs < kBlockPairs ? npairs - b * kBlockPairs : kBlockPairs;
    for (int j = 0; j < j1; ++j) {
      const unsigned short* w = panel + static_cast<size_t>(b * kBlockPairs + j) * (2 * kPanel);
      const __m512bh w0 = wpair(w), w1 = wpair(w + 2 * kLanes);
      for (int c = 0; c < C; ++c) {
        const __m512bh xb = bcast(xp[c][j]);
        a0[c] = _mm512_dpbf16_ps(a0[c], w0, xb);
        a1[c] = _mm512_dpbf16_ps(a1[c], w1, xb);
      }
    }
  }
  for (int c = 0; c < C; ++c) {
    vstore(ys[c], a0[c]);
    vstore(ys[c] + kLanes, a1[c]);
  }
}

// NP panels x 1 column (batch 1): 2*NP accumulator chains, the x block converted once.
template <int NP>
inline void dp_multipanel(const unsigned short* panel0, size_t panel_stride, int in, const float* x,
                          float* y, const float* init_shared, const float* init) {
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
  const int npairs = (in + 1) / 2;
  alignas(64) unsigned int xp[kBlockPairs];
  for (int b = 0; b * kBlockPairs < npairs; ++b) {
    convert_block(x, in, b, xp);
    const int j1 = npairs - b * kBlockPairs < kBlockPairs ? npairs - b * kBlockPairs : kBlockPairs;
    for (int j = 0; j < j1; ++j) {
      const __m512bh xb = bcast(xp[j]);
      const size_t off = static_cast<size_t>(b * kBlockPairs + j) * (2 * kPanel);
      for (int p = 0; p < NP; ++p) {
        const unsigned short* w = panel0 + p * panel_stride + off;
        a[p][0] = _mm512_dpbf16_ps(a[p][0], wpair(w), xb);
        a[p][1] = _mm512_dpbf16_ps(a[p][1], wpair(w + 2 * kLanes), xb);
      }
    }
  }
  for (int p = 0; p < NP; ++p) {
    vstore(y + p * kPanel, a[p][0]);
    vstore(y + p * kPanel + kLanes, a[p][1]);
  }
}

template <int C>
inline void dp_run_tile(const unsigned short* panel, int in, size_t j0, size_t row0, const float* x,
                        size_t ldx, float* y, size_t ldy, const float* init_shared,
                        const float* init_sample, size_t ldi) {
  const float* xs[C];
  float* ys[C];
  const float* inits[C];
  for (int c = 0; c < C; ++c) {
    xs[c] = x + (j0 + c) * ldx;
    ys[c] = y + (j0 + c) * ldy + row0;
    inits[c] = init_sample ? init_sample + (j0 + c) * ldi + row0 : nullptr;
  }
  dp_tile<C>(panel, in, xs, ys, init_shared ? init_shared + row0 : nullptr, inits);
}

template <int C>
inline void dp_run_tail(size_t cols, const unsigned short* panel, int in, size_t j0, size_t row0,
                        const float* x, size_t ldx, float* y, size_t ldy, const float* init_shared,
                        const float* init_sample, size_t ldi) {
  if (cols == static_cast<size_t>(C)) {
    dp_run_tile<C>(panel, in, j0, row0, x, ldx, y, ldy, init_shared, init_sample, ldi);
    return;
  }
  if constexpr (C > 1)
    dp_run_tail<C - 1>(cols, panel, in, j0, row0, x, ldx, y, ldy, init_shared, init_sample, ldi);
}

// Tiles of 8 columns: 16 accumulators plus the x pair buffers stay in registers and L1.
constexpr int kDpTileCols = 8;

void linear_dpbf16(const unsigned short* panels, int in, int out_pad, size_t n, const float* x,
                   size_t ldx, float* y, size_t ldy, const float* init_shared,
                   const float* init_sample, size_t ldi) {
  const size_t npanel = static_cast<size_t>(out_pad) / kPanel;
  const size_t panel_stride = static_cast<size_t>((in + 1) / 2) * 2 * kPanel;
  if (n == 1) {
    size_t p = 0;
    for (; p + kMultiPanels <= npanel; p += kMultiPanels) {
      const size_t row0 = p * kPanel;
      dp_multipanel<kMultiPanels>(panels + p * panel_stride, panel_stride, in, x, y + row0,
                                  init_shared ? init_shared + row0 : nullptr,
                                  init_sample ? init_sample + row0 : nullptr);
    }
    for (; p < npanel; ++p) {
      const size_t row0 = p * kPanel;
      dp_multipanel<1>(panels + p * panel_stride, panel_stride, in, x, y + row0,
                       init_shared ? init_shared + row0 : nullptr,
                       init_sample ? init_sample + row0 : nullptr);
    }
    return;
  }
  for (size_t p = 0; p < npanel; ++p) {
    const unsigned short* panel = panels + p * panel_stride;
    const size_t row0 = p * kPanel;
    size_t j = 0;
    for (; j + kDpTileCols <= n; j += kDpTileCols)
      dp_run_tile<kDpTileCols>(panel, in, j, row0, x, ldx, y, ldy, init_shared, init_sample, ldi);
    if (j < n)
      dp_run_tail<kDpTileCols - 1>(n - j, panel, in, j, row0, x, ldx, y, ldy, init_shared,
                                   init_sample, ldi);
  }
}

}  // namespace

extern const KernelSet kAvx512Bf16Kernels = {Isa::kAvx512Bf16, "avx512bf16",   kLanes,
                                             kPanel,           &linear_impl,   &mish_impl,
                                             &relu_impl,       &linear_dpbf16, Bf16Layout::kPairs};

}  // namespace dia::kernels
