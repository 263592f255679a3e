// The portable kernel path: one float per "vector", plain C++ with the FMA of the C
// library (__builtin_fmaf is fmaf / std::fma: one rounding, as the SIMD FMAs). Compiled
// with AVX off (-mno-avx, runtime/CMakeLists.txt) so it contains no instruction newer than
// the compiler's baseline, and run when CPUID shows neither AVX2+FMA nor AVX-512 (or
// DIA_ISA=generic). It is the reference the other paths are tested against bit for bit
// (tests/runtime/test_runtime_isa.cpp). Only kernel_set.h may be included here
// (runtime/kernel_set.h says why); the builtins below need no header.
#include "runtime/kernel_set.h"

#if defined(__AVX__) || defined(__FMA__)
#error "kernels_generic.cpp must be compiled without AVX and FMA (-mno-avx)"
#endif

namespace dia::kernels {
namespace {

using V = float;
constexpr int kLanes = 1;
constexpr int kTileCols = 6;

inline V vload(const float* p) { return *p; }
inline void vstore(float* p, V v) { *p = v; }
inline V vset1(float x) { return x; }
inline V vadd(V a, V b) { return a + b; }
inline V vmul(V a, V b) { return a * b; }
inline V vdiv(V a, V b) { return a / b; }
inline V vfma(V a, V b, V c) { return __builtin_fmaf(a, b, c); }
// minps/maxps semantics: the second operand when either is NaN or both are zero.
inline V vmin(V a, V b) { return a < b ? a : b; }
inline V vmax(V a, V b) { return a > b ? a : b; }
inline V vround(V a) { return __builtin_nearbyintf(a); }  // default mode: nearest even
inline V vpow2i(V n) {
  const int i = (static_cast<int>(n) + 127) << 23;
  float f;
  __builtin_memcpy(&f, &i, sizeof f);
  return f;
}

inline V wload(const float* p) { return *p; }
inline V wload(const unsigned short* p) {
  const unsigned int i = static_cast<unsigned int>(*p) << 16;
  float f;
  __builtin_memcpy(&f, &i, sizeof f);
  return f;
}

#include "runtime/kernels_simd.inc"

}  // namespace

extern const KernelSet kGenericKernels = {Isa::kGeneric, "generic",        kLanes,
                                          kPanel,        &linear_impl,     &mish_impl,
                                          &relu_impl,    &linear_bf16_impl, Bf16Layout::kRows};

}  // namespace dia::kernels
