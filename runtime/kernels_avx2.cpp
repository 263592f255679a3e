// The AVX2 + FMA kernel path (8 floats per vector, 16 registers). Compiled with -mavx2
// -mfma and AVX-512 explicitly off (runtime/CMakeLists.txt), also in a -march=native
// build, so it is exactly the code an AVX2-only CPU runs. Only <immintrin.h> and
// kernel_set.h may be included here (runtime/kernel_set.h says why).
#include <immintrin.h>

#include "runtime/kernel_set.h"

#if !defined(__AVX2__) || !defined(__FMA__) || defined(__AVX512F__)
#error "kernels_avx2.cpp must be compiled with -mavx2 -mfma -mno-avx512f"
#endif

namespace dia::kernels {
namespace {

using V = __m256;
constexpr int kLanes = 8;
constexpr int kTileCols = 6;  // 12 accumulators of 16 registers

inline V vload(const float* p) { return _mm256_load_ps(p); }
inline void vstore(float* p, V v) { _mm256_store_ps(p, v); }
inline V vset1(float x) { return _mm256_set1_ps(x); }
inline V vadd(V a, V b) { return _mm256_add_ps(a, b); }
inline V vmul(V a, V b) { return _mm256_mul_ps(a, b); }
inline V vdiv(V a, V b) { return _mm256_div_ps(a, b); }
inline V vfma(V a, V b, V c) { return _mm256_fmadd_ps(a, b, c); }
inline V vmin(V a, V b) { return _mm256_min_ps(a, b); }
inline V vmax(V a, V b) { return _mm256_max_ps(a, b); }
inline V vround(V a) { return _mm256_round_ps(a, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC); }
inline V vpow2i(V n) {
  __m256i i = _mm256_cvtps_epi32(n);
  i = _mm256_slli_epi32(_mm256_add_epi32(i, _mm256_set1_epi32(127)), 23);
  return _mm256_castsi256_ps(i);
}

inline V wload(const float* p) { return vload(p); }
inline V wload(const unsigned short* p) {
  const __m128i h = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
  return _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_cvtepu16_epi32(h), 16));
}

#include "runtime/kernels_simd.inc"

}  // namespace

extern const KernelSet kAvx2Kernels = {Isa::kAvx2,  "avx2",           kLanes,
                                       kPanel,      &linear_impl,     &mish_impl,
                                       &relu_impl,  &linear_bf16_impl, Bf16Layout::kRows};

}  // namespace dia::kernels
