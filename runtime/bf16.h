// bfloat16 (issue 13 item 3, docs/RUNTIME.md "bf16 weights"): the upper 16 bits of an IEEE
// float32 (sign, 8 exponent bits, 7 mantissa bits). Widening is exact (a 16-bit shift);
// narrowing rounds to nearest, ties to even, on the bit pattern, which is IEEE
// roundTiesToEven for every finite value including subnormals: a finite float beyond the
// largest bf16 (3.3895e38, bits 0x7F7F) by half an ulp or more rounds to +-Inf. Inf stays Inf;
// a NaN stays a NaN of the same sign with its top 7 payload bits kept and the quiet bit set
// (so it cannot round to Inf). The checkpoint validator refuses non-finite and
// |v| > 1e15 weights before anything is rounded, so only finite values in range are ever
// stored as bf16.
#pragma once

#include <cstdint>
#include <cstring>

namespace dia {

inline uint16_t bf16_from_float(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  if ((u & 0x7FFFFFFFu) > 0x7F800000u) return static_cast<uint16_t>((u >> 16) | 0x0040u);  // NaN
  // Add just under half an ulp of bf16, plus one if the kept part is odd (ties to even);
  // a carry out of the mantissa increments the exponent, up to Inf, as IEEE rounding does.
  u += 0x7FFFu + ((u >> 16) & 1u);
  return static_cast<uint16_t>(u >> 16);
}

inline float bf16_to_float(uint16_t h) {
  const uint32_t u = static_cast<uint32_t>(h) << 16;
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

// f rounded to the nearest bf16, as a float (exact: bf16_to_float(bf16_from_float(f))).
inline float bf16_round(float f) { return bf16_to_float(bf16_from_float(f)); }

// Whether f is exactly a bf16 value (its low 16 bits are zero).
inline bool is_bf16_exact(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return (u & 0xFFFFu) == 0;
}

}  // namespace dia
