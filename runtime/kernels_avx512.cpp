// The AVX-512 kernel path (16 floats per vector, 32 registers). Compiled with -mavx512f
// -mfma (runtime/CMakeLists.txt) whatever the rest of the build uses; run only when
// runtime/isa.cpp has seen AVX-512F in CPUID. Only <immintrin.h> and kernel_set.h may be
// included here (runtime/kernel_set.h says why).
#include <immintrin.h>

#include "runtime/kernel_set.h"

#if !defined(__AVX512F__) || !defined(__FMA__)
#error "kernels_avx512.cpp must be compiled with -mavx512f -mfma"
#endif
#if defined(__GNUC__) && !defined(__clang__)
// GCC 12's AVX-512 intrinsics pass _mm512_undefined_ps() as the unused merge source of
// unmasked operations, which -Wmaybe-uninitialized reports once they are inlined (a known
// false positive); nothing in this file reads an uninitialised value.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif

namespace dia::kernels {
namespace {

using V = __m512;
constexpr int kLanes = 16;
constexpr int kTileCols = 12;  // 24 accumulators of 32 registers

inline V vload(const float* p) { return _mm512_load_ps(p); }
inline void vstore(float* p, V v) { _mm512_store_ps(p, v); }
inline V vset1(float x) { return _mm512_set1_ps(x); }
inline V vadd(V a, V b) { return _mm512_add_ps(a, b); }
inline V vmul(V a, V b) { return _mm512_mul_ps(a, b); }
inline V vdiv(V a, V b) { return _mm512_div_ps(a, b); }
inline V vfma(V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); }
inline V vmin(V a, V b) { return _mm512_min_ps(a, b); }
inline V vmax(V a, V b) { return _mm512_max_ps(a, b); }
inline V vround(V a) {
  return _mm512_roundscale_ps(a, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
}
inline V vpow2i(V n) {
  __m512i i = _mm512_cvtps_epi32(n);
  i = _mm512_slli_epi32(_mm512_add_epi32(i, _mm512_set1_epi32(127)), 23);
  return _mm512_castsi512_ps(i);
}

inline V wload(const float* p) { return vload(p); }
inline V wload(const unsigned short* p) {
  const __m256i h = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
  return _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32(h), 16));
}

#include "runtime/kernels_simd.inc"

}  // namespace

extern const KernelSet kAvx512Kernels = {Isa::kAvx512,  "avx512",          kLanes,
                                         kPanel,       &linear_impl,      &mish_impl,
                                         &relu_impl,   &linear_bf16_impl, Bf16Layout::kRows};

}  // namespace dia::kernels
