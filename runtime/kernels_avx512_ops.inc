// The AVX-512 vector primitives kernels_simd.inc is written in (16 floats per vector, 32
// registers), shared by the avx512 and avx512bf16 paths so that their float32 kernels are one
// code and compute the same bits. Included inside dia::kernels' anonymous namespace of a file
// compiled with -mavx512f -mfma, after <immintrin.h>.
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
