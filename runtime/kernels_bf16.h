// bf16 weights in the kernels (issue 13 item 3, docs/RUNTIME.md "bf16 weights").
//
// A Linear packed by pack_linear_bf16 stores each weight as the bf16 nearest to it
// (runtime/bf16.h, ties to even); biases, activations, LayerNorm, the time-embedding table
// and the accumulators stay float. Which bits each kernel path gives:
//   * generic, avx2, avx512 (emulated: Bf16Layout::kRows): each bf16 weight is widened to
//     its float (exact) and fed to the same init-then-one-FMA-per-k loop as the fp32
//     kernels. So these three paths give the SAME bits as each other, and the same bits as
//     the fp32 kernels run on the bf16-rounded weights (tests/runtime/test_runtime_bf16.cpp).
//   * avx512bf16 (Bf16Layout::kPairs): VDPBF16PS needs bf16 on both sides, so each Linear's
//     input is rounded to bf16 as well (VCVTNE2PS2BF16, nearest even) and the products are
//     accumulated a pair of k at a time. Its bits differ from the emulated paths (the
//     activations lose 16 bits); they are deterministic and independent of the batch and a
//     sample's position in it, as on every path. The test checks it against a scalar
//     model of the instruction (dpbf16_reference) and bounds its distance to the emulated
//     result.
#pragma once

#include <cstddef>
#include <cstdint>

#include "runtime/kernels.h"

namespace dia::kernels {

// As pack_linear (same panel height, out_pad and bias) with the weights rounded to bf16 and
// laid out in ks.bf16_layout. Rounding a value that already is a bf16 (a converted
// checkpoint's) changes nothing.
PackedLinear pack_linear_bf16(const KernelSet& ks, const LinearWeights& w, int col_begin, int cols,
                              bool with_bias);

// The avx512bf16 path's arithmetic for one output element, in scalar code (for tests):
// acc = init; for each k-pair i (the last padded with zeros when `in` is odd):
// acc = dpbf16(acc, (w[2i], w[2i+1]), (bf16(x[2i]), bf16(x[2i+1]))), where one dpbf16 step
// is Intel's definition of VDPBF16PS (SDM: the odd product is added first, then the even
// one, each as a float FMA with round-to-nearest-even; inputs denormal-as-zero, results
// flushed to zero) and bf16(x) is VCVTNE2PS2BF16's rounding (nearest even; a denormal x
// becomes a signed zero). w holds bf16 values as floats.
float dpbf16_reference(const float* w, const float* x, int in, float init);

}  // namespace dia::kernels
