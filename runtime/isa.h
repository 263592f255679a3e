// Run-time choice of the kernel path (issue 13 item 1, docs/RUNTIME.md "ISA dispatch").
//
// A Policy picks its path when it is built (Policy::create, hence dia_policy_load*),
// because the packed weight layout depends on the SIMD width; all its sessions use it.
// The automatic choice is the best path this CPU runs: AVX-512 with AVX512_BF16, else
// AVX-512 (AVX-512F in CPUID, ZMM state enabled by the OS), else AVX2 + FMA, else generic.
// The environment variable DIA_ISA=avx512bf16|avx512|avx2|generic forces one (for tests and
// benchmarks); an unknown value or a path this CPU cannot run makes the policy load fail
// with a message instead of crashing later. Every path gives the same bits with fp32
// weights (runtime/kernels.h); with bf16 weights avx512bf16 differs from the other three,
// which agree (runtime/kernels_bf16.h).
#pragma once

#include <string>

#include "runtime/kernel_set.h"

namespace dia::kernels {

// "generic", "avx2", "avx512", "avx512bf16".
const char* isa_name(Isa isa);
// Whether this CPU (and OS) can run the path. kGeneric always.
bool isa_supported(Isa isa);
// The best supported path (CPUID only; DIA_ISA is not consulted).
Isa best_isa();
// The kernel table of a path (whether or not this CPU runs it).
const KernelSet& kernel_set(Isa isa);

enum class IsaChoice { kOk, kUnknownName, kUnsupported };
// Parses a DIA_ISA value ("avx512bf16", "avx512", "avx2", "generic"; NULL or "" = automatic, i.e.
// best_isa()). kUnknownName / kUnsupported leave *isa alone and put a message naming the
// value and the accepted ones (or the missing CPU feature) in *error (may be NULL).
IsaChoice parse_isa(const char* value, Isa* isa, std::string* error);
// parse_isa(getenv("DIA_ISA"), ...): the choice a new Policy makes.
IsaChoice isa_from_environment(Isa* isa, std::string* error);

}  // namespace dia::kernels
