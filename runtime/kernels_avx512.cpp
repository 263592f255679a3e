// The AVX-512 kernel path (16 floats per vector, 32 registers). Compiled with -mavx512f
// -mfma (runtime/CMakeLists.txt) whatever the rest of the build uses; run only when
// runtime/isa.cpp has seen AVX-512F in CPUID. Only <immintrin.h> and kernel_set.h may be
// included here (runtime/kernel_set.h says why), besides the .inc kernel sources.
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

#include "runtime/kernels_avx512_ops.inc"
#include "runtime/kernels_simd.inc"

}  // namespace

extern const KernelSet kAvx512Kernels = {Isa::kAvx512,  "avx512",          kLanes,
                                         kPanel,       &linear_impl,      &mish_impl,
                                         &relu_impl,   &linear_bf16_impl, Bf16Layout::kRows};

}  // namespace dia::kernels
