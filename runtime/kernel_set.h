// The per-ISA kernel table (issue 13 item 1). One build of libdia carries three copies of
// the SIMD kernels, each compiled in its own translation unit with its own instruction-set
// flags: kernels_avx512.cpp (-mavx512f -mfma), kernels_avx2.cpp (-mavx2 -mfma, AVX-512
// off) and kernels_generic.cpp (no AVX at all, std::fma in software or by libm's ifunc).
// runtime/isa.h picks one by CPUID or the DIA_ISA variable; runtime/kernels.h calls
// through the table.
//
// Why this header holds nothing but a plain struct and declarations: the per-ISA
// translation units include it, and any inline function or template instantiated in them
// would be compiled with that unit's flags; the linker keeps one copy of such a function
// for the whole library, so an AVX-512 copy could end up being called on the AVX2 path of
// a CPU without AVX-512. The per-ISA units therefore include only this header and
// <immintrin.h> (whose intrinsics are always inlined, never emitted), and keep all their
// code in anonymous namespaces; the ctest runtime.isa_objects_have_no_weak_symbols checks
// that their objects define no weak (mergeable) function.
#pragma once

#include <cstddef>

namespace dia::kernels {

// The kernel paths, in order of preference. kAvx512Bf16 (AVX-512F + AVX512_BF16) runs the
// AVX-512 fp32 kernels unchanged and differs only for bf16 weights (kernels_bf16.h).
enum class Isa : int { kGeneric = 0, kAvx2 = 1, kAvx512 = 2, kAvx512Bf16 = 3 };

// How a path packs bf16 weights (runtime/kernels_bf16.h): kRows as the float panels
// ([in][panel] values, one bf16 each), kPairs as k-pairs for VDPBF16PS ([ceil(in/2)][panel][2],
// the pair (W[r][2i], W[r][2i+1]) in one 32-bit lane, a zero pad when in is odd).
enum class Bf16Layout : int { kRows = 0, kPairs = 1 };

// Every fp32 kernel computes each output element in the same fixed sequential FMA order
// (runtime/kernels.h), so the four tables give the same bits for the same input.
struct KernelSet {
  Isa isa;
  const char* name;  // "generic", "avx2", "avx512", "avx512bf16" (the DIA_ISA spellings)
  int lanes;         // floats per SIMD vector: 1, 8, 16, 16
  int panel;         // output rows per packed weight panel: 2 * lanes
  // Y[j][0..out_pad) = init_shared + init_sample[j] + sum_k W[.][k] X[j][k] over panels
  // packed with this table's `panel` (kernels::linear documents the arguments).
  void (*linear)(const float* panels, int in, int out_pad, size_t n, const float* x, size_t ldx,
                 float* y, size_t ldy, const float* init_shared, const float* init_sample,
                 size_t ldi);
  // dst[i] = mish(src[i]) / relu(src[i]) for i < count (count a multiple of lanes, both
  // 64-byte aligned; dst may equal src).
  void (*mish)(const float* src, float* dst, size_t count);
  void (*relu)(const float* src, float* dst, size_t count);
  // As linear, with the weights stored as bf16 (the upper 16 bits of the float they denote)
  // in `bf16_layout`; activations, init terms and accumulation stay float
  // (runtime/kernels_bf16.h says which paths give which bits).
  void (*linear_bf16)(const unsigned short* panels, int in, int out_pad, size_t n, const float* x,
                      size_t ldx, float* y, size_t ldy, const float* init_shared,
                      const float* init_sample, size_t ldi);
  Bf16Layout bf16_layout;
};

// Defined in kernels_<isa>.cpp. Constant-initialised (no constructor runs at load), so
// they are usable from any static initialiser.
extern const KernelSet kGenericKernels;
extern const KernelSet kAvx2Kernels;
extern const KernelSet kAvx512Kernels;
extern const KernelSet kAvx512Bf16Kernels;

}  // namespace dia::kernels
