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

// The kernel paths, in order of preference.
enum class Isa : int { kGeneric = 0, kAvx2 = 1, kAvx512 = 2 };

// Every kernel computes each output element in the same fixed sequential FMA order
// (runtime/kernels.h), so the three tables give the same bits for the same input.
struct KernelSet {
  Isa isa;
  const char* name;  // "generic", "avx2", "avx512" (the DIA_ISA spellings)
  int lanes;         // floats per SIMD vector: 1, 8, 16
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
};

// Defined in kernels_<isa>.cpp. Constant-initialised (no constructor runs at load), so
// they are usable from any static initialiser.
extern const KernelSet kGenericKernels;
extern const KernelSet kAvx2Kernels;
extern const KernelSet kAvx512Kernels;

}  // namespace dia::kernels
