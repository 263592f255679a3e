// Inference kernels of the runtime: prepacked Linear layers and the activations.
//
// Why hand kernels rather than Eigen's GEMV/GEMM: dia.h promises that sample i of a batch
// equals the i-th of n sequential calls, bit for bit. Eigen's matrix-vector and
// matrix-matrix products reduce in different orders (and GEMM's blocking depends on the
// shape), so batch and single results would differ in the last bits. Here every output
// element is   acc = init;  for k = 0..in-1: acc = fma(W[r][k], x[k], acc)   - one fixed
// sequential order, whatever the batch size, the tile a column falls into, or the SIMD
// width. One build carries three copies of the SIMD code (AVX-512, AVX2 + FMA, generic;
// runtime/kernel_set.h) and a Policy picks one at load (runtime/isa.h): all three give
// identical bits (tests/runtime/test_runtime_isa.cpp). bench/runtime measures these
// kernels against Eigen's GEMV (streaming bound) and GEMM (SGEMM throughput), and each
// path against the others (dia_bench_isa).
#pragma once

#include <cstddef>
#include <cstdint>
#include <algorithm>
#include <cstring>
#include <memory>
#include <new>

#include "runtime/kernel_set.h"
#include "runtime/model.h"

namespace dia::kernels {

// SIMD width in floats of the path best_isa() picks on this CPU (16 with AVX-512, 8 with
// AVX2, 1 otherwise). A kernel path's own width and panel height (weights are packed in
// panels of `panel` output rows) are KernelSet::lanes and ::panel.
int simd_lanes();
constexpr int kAlignment = 64;
constexpr int kMaxLanes = 16;  // the widest path's lanes (a buffer of this many floats fits any)

inline size_t round_up(size_t v, size_t m) { return (v + m - 1) / m * m; }

// 64-byte aligned array of T (float, or uint16_t for bf16 weights), zero-initialised.
// Allocation only at construction.
template <typename T>
class AlignedArray {
 public:
  AlignedArray() = default;
  explicit AlignedArray(size_t n) : size_(n) {
    const size_t bytes = round_up(std::max<size_t>(n, 1) * sizeof(T), kAlignment);
    T* p = static_cast<T*>(::operator new(bytes, std::align_val_t(kAlignment)));
    std::memset(static_cast<void*>(p), 0, bytes);
    data_.reset(p);
  }
  T* data() { return data_.get(); }
  const T* data() const { return data_.get(); }
  size_t size() const { return size_; }
  T& operator[](size_t i) { return data_[i]; }
  T operator[](size_t i) const { return data_[i]; }

 private:
  struct Free {
    void operator()(T* p) const { ::operator delete(p, std::align_val_t(kAlignment)); }
  };
  std::unique_ptr<T[], Free> data_;
  size_t size_ = 0;
};
using AlignedFloats = AlignedArray<float>;

// A Linear layer's weight columns [col_begin, col_begin + in) packed into panels for one
// kernel path: panel p holds rows p*P .. p*P+P-1 (P = kernels->panel) as [in][P]
// contiguous floats (rows past `out` are zero), so a kernel streams each panel front to
// back. The bias is padded with zeros to out_pad. The layer records the path it was packed
// for, and linear() runs that path's kernel, so a panel layout never meets a kernel of
// another width.
// With bf16 weights (pack_linear_bf16, runtime/kernels_bf16.h) `panels` is empty and
// `panels_bf16` holds the panels in the path's Bf16Layout; linear() then runs
// KernelSet::linear_bf16.
struct PackedLinear {
  int in = 0;
  int out = 0;
  int out_pad = 0;  // round_up(out, kernels->panel)
  const KernelSet* kernels = nullptr;
  AlignedFloats panels;
  AlignedFloats bias;  // out_pad (zeros if packed without bias)
  bool bf16 = false;
  AlignedArray<uint16_t> panels_bf16;
};
PackedLinear pack_linear(const KernelSet& ks, const LinearWeights& w, int col_begin, int cols,
                         bool with_bias);

// Y[j][0..out_pad) = init_shared + init_sample[j] + sum_k W[.][k] X[j][k] for j < n, in
// the fixed order described above (init terms: NULL = 0; init = init_sample + init_shared
// in that order, then the FMAs). X[j] is x + j*ldx (W.in floats), Y[j] is y + j*ldy,
// init_sample[j] is init_sample + j*ldi. y may alias init_sample (same ld) but not x.
void linear(const PackedLinear& w, size_t n, const float* x, size_t ldx, float* y, size_t ldy,
            const float* init_shared, const float* init_sample, size_t ldi);

// In place over `count` floats (count a multiple of ks.lanes, data aligned): Mish
// x tanh(softplus(x)) or ReLU max(x, 0) (SPEC 2). Mish uses tanh(log(1+e)) =
// e(e+2)/(e(e+2)+2), e = exp(min(x, 20)), with a polynomial exp written for every SIMD
// width with the same operations, so results are identical across paths and positions.
// ELU, GELU, Tanh and Softplus (DPPO's other activations, schema version 2) are computed
// element by element with the C library's expm1/erf/tanh/log1p, as torch.nn defines them;
// they are rarer and not on the fast path.
void activate(const KernelSet& ks, Activation act, float* data, size_t count);
// dst = act(src), same rules.
void activate_copy(const KernelSet& ks, Activation act, const float* src, float* dst, size_t count);

// nn.LayerNorm over each of n rows of `width` floats: row j is src + j*ld, written to
// dst + j*ld (dst may equal src). Mean and biased variance are accumulated in double in
// index order, so the result does not depend on the batch. Floats past `width` in a row
// are left untouched.
void layer_norm(const float* weight, const float* bias, float eps, int width, size_t n,
                const float* src, float* dst, size_t ld);

// The Mish of the kernels above (same formula and polynomial) on one value, for tests:
// on the given path, or on best_isa()'s.
float mish_kernel_scalar(const KernelSet& ks, float x);
float mish_kernel_scalar(float x);

}  // namespace dia::kernels
