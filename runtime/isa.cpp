#include "runtime/isa.h"

#include <cstdlib>
#include <cstring>

namespace dia::kernels {

const char* isa_name(Isa isa) { return kernel_set(isa).name; }

bool isa_supported(Isa isa) {
  // GCC's and Clang's __builtin_cpu_supports read CPUID once and report AVX / AVX-512
  // features only when XGETBV shows the OS saves their registers. __builtin_cpu_init runs
  // that read (idempotent); libgcc's constructor does it too, but a policy loaded from
  // another library's static initialiser could come first.
  __builtin_cpu_init();
  switch (isa) {
    case Isa::kGeneric:
      return true;
    case Isa::kAvx2:
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    case Isa::kAvx512:
      // The kernels use AVX-512F instructions only (loads, FMA, min/max, roundscale,
      // 32-bit integer shifts); the AVX2 check covers the 256-bit code the compiler may
      // use elsewhere in that unit.
      return __builtin_cpu_supports("avx512f") && isa_supported(Isa::kAvx2);
    case Isa::kAvx512Bf16:
      // VDPBF16PS and VCVTNE2PS2BF16 (AVX512_BF16, e.g. Zen 4, Cooper Lake, Sapphire
      // Rapids) on top of the AVX-512 path.
      return __builtin_cpu_supports("avx512bf16") && isa_supported(Isa::kAvx512);
  }
  return false;
}

Isa best_isa() {
  if (isa_supported(Isa::kAvx512Bf16)) return Isa::kAvx512Bf16;
  if (isa_supported(Isa::kAvx512)) return Isa::kAvx512;
  if (isa_supported(Isa::kAvx2)) return Isa::kAvx2;
  return Isa::kGeneric;
}

const KernelSet& kernel_set(Isa isa) {
  switch (isa) {
    case Isa::kAvx512Bf16:
      return kAvx512Bf16Kernels;
    case Isa::kAvx512:
      return kAvx512Kernels;
    case Isa::kAvx2:
      return kAvx2Kernels;
    case Isa::kGeneric:
      break;
  }
  return kGenericKernels;
}

IsaChoice parse_isa(const char* value, Isa* isa, std::string* error) {
  if (!value || !*value) {
    *isa = best_isa();
    return IsaChoice::kOk;
  }
  for (Isa c : {Isa::kAvx512Bf16, Isa::kAvx512, Isa::kAvx2, Isa::kGeneric}) {
    if (std::strcmp(value, isa_name(c)) != 0) continue;
    if (!isa_supported(c)) {
      if (error)
        *error = std::string("DIA_ISA=") + value + ": this CPU does not support " +
                 (c == Isa::kAvx512Bf16 ? "AVX-512F and AVX512_BF16"
                  : c == Isa::kAvx512 ? "AVX-512F"
                                      : "AVX2 and FMA") +
                 " (best available: " + isa_name(best_isa()) + ")";
      return IsaChoice::kUnsupported;
    }
    *isa = c;
    return IsaChoice::kOk;
  }
  if (error)
    *error = std::string("DIA_ISA='") + value +
             "' is not a kernel path: use avx512bf16, avx512, avx2 or generic (or unset it for the "
             "best one)";
  return IsaChoice::kUnknownName;
}

IsaChoice isa_from_environment(Isa* isa, std::string* error) {
  return parse_isa(std::getenv("DIA_ISA"), isa, error);
}

}  // namespace dia::kernels
