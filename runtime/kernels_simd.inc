// The SIMD kernels of runtime/kernels.h, written once for every vector width. Included by
// kernels_avx512.cpp, kernels_avx2.cpp and kernels_generic.cpp inside an anonymous
// namespace after each defines
//   V                       the vector type (__m512, __m256, float)
//   kLanes, kTileCols       floats per V; batch columns per tile (register budget)
//   vload vstore vset1 vadd vmul vdiv vfma vmin vmax vround vpow2i
//   wload(const float*)           = vload (a weight panel of floats)
//   wload(const unsigned short*)  kLanes bf16 weights widened to float (bits << 16); bf16
//                                 panels need only 2-byte alignment (kLanes * 2 bytes)
// with the same IEEE semantics on every width: vfma is one fused multiply-add, vmin(a, b)
// / vmax(a, b) return b when either is NaN or both are zero (as minps/maxps do), vround
// rounds to nearest even, vpow2i(n) = 2^n for integral n in [-126, 127]. Nothing here may
// include a header (see runtime/kernel_set.h for why).

constexpr int kPanel = 2 * kLanes;
constexpr int kMultiPanels = 4;

// Cephes-style expf: x = n ln2 + r, |r| <= ln2/2, exp(r) by a degree-5 polynomial, then
// scaled by 2^n. Inputs are clamped to [-87.3, 88.3] (the float range). The same
// operations in the same order on every width, so Mish is bit-identical across paths.
inline V vexp(V x) {
  x = vmin(vmax(x, vset1(-87.3f)), vset1(88.3f));
  const V n = vround(vmul(x, vset1(1.44269504088896341f)));
  V r = vfma(n, vset1(-0.693359375f), x);
  r = vfma(n, vset1(2.12194440e-4f), r);
  V p = vset1(1.9875691500e-4f);
  p = vfma(p, r, vset1(1.3981999507e-3f));
  p = vfma(p, r, vset1(8.3334519073e-3f));
  p = vfma(p, r, vset1(4.1665795894e-2f));
  p = vfma(p, r, vset1(1.6666665459e-1f));
  p = vfma(p, r, vset1(5.0000001201e-1f));
  p = vfma(p, vmul(r, r), vadd(r, vset1(1.0f)));
  return vmul(p, vpow2i(n));
}

// Mish: x tanh(softplus(x)) = x e(e+2)/(e(e+2)+2), e = exp(min(x, 20)).
inline V vmish(V x) {
  const V e = vexp(vmin(x, vset1(20.0f)));
  const V num = vmul(e, vadd(e, vset1(2.0f)));
  return vmul(x, vdiv(num, vadd(num, vset1(2.0f))));
}

inline V vrelu(V x) { return vmax(x, vset1(0.0f)); }

// One panel (kPanel rows = 2 vectors) x C columns. Each output element: init, then one
// FMA per k in increasing k.
template <int C, typename WT>
inline void tile(const WT* panel, int in, const float* const* xs, float* const* ys,
                 const float* init_shared, const float* const* inits) {
  V a0[C], a1[C];
  for (int c = 0; c < C; ++c) {
    V i0 = vset1(0.0f), i1 = vset1(0.0f);
    if (inits[c]) {
      i0 = vload(inits[c]);
      i1 = vload(inits[c] + kLanes);
    }
    if (init_shared) {
      i0 = vadd(i0, vload(init_shared));
      i1 = vadd(i1, vload(init_shared + kLanes));
    }
    a0[c] = i0;
    a1[c] = i1;
  }
  for (int k = 0; k < in; ++k) {
    const V w0 = wload(panel + static_cast<size_t>(k) * kPanel);
    const V w1 = wload(panel + static_cast<size_t>(k) * kPanel + kLanes);
    for (int c = 0; c < C; ++c) {
      const V xb = vset1(xs[c][k]);
      a0[c] = vfma(w0, xb, a0[c]);
      a1[c] = vfma(w1, xb, a1[c]);
    }
  }
  for (int c = 0; c < C; ++c) {
    vstore(ys[c], a0[c]);
    vstore(ys[c] + kLanes, a1[c]);
  }
}

// NP panels x 1 column: the batch-1 (matrix-vector) case, with 2*NP independent
// accumulator chains so the FMA latency does not bound the weight stream.
template <int NP, typename WT>
inline void multipanel(const WT* panel0, size_t panel_stride, int in, const float* x, float* y,
                       const float* init_shared, const float* init) {
  V a[NP][2];
  for (int p = 0; p < NP; ++p) {
    V i0 = vset1(0.0f), i1 = vset1(0.0f);
    if (init) {
      i0 = vload(init + p * kPanel);
      i1 = vload(init + p * kPanel + kLanes);
    }
    if (init_shared) {
      i0 = vadd(i0, vload(init_shared + p * kPanel));
      i1 = vadd(i1, vload(init_shared + p * kPanel + kLanes));
    }
    a[p][0] = i0;
    a[p][1] = i1;
  }
  for (int k = 0; k < in; ++k) {
    const V xb = vset1(x[k]);
    for (int p = 0; p < NP; ++p) {
      const WT* w = panel0 + p * panel_stride + static_cast<size_t>(k) * kPanel;
      a[p][0] = vfma(wload(w), xb, a[p][0]);
      a[p][1] = vfma(wload(w + kLanes), xb, a[p][1]);
    }
  }
  for (int p = 0; p < NP; ++p) {
    vstore(y + p * kPanel, a[p][0]);
    vstore(y + p * kPanel + kLanes, a[p][1]);
  }
}

template <int C, typename WT>
inline void run_tile(const WT* panel, int in, size_t j0, size_t row0, const float* x,
                     size_t ldx, float* y, size_t ldy, const float* init_shared,
                     const float* init_sample, size_t ldi) {
  const float* xs[C];
  float* ys[C];
  const float* inits[C];
  for (int c = 0; c < C; ++c) {
    xs[c] = x + (j0 + c) * ldx;
    ys[c] = y + (j0 + c) * ldy + row0;
    inits[c] = init_sample ? init_sample + (j0 + c) * ldi + row0 : nullptr;
  }
  tile<C>(panel, in, xs, ys, init_shared ? init_shared + row0 : nullptr, inits);
}

// The last cols < kTileCols columns of a panel: the tile of exactly that width (so every
// accumulator is a live column and the order per element stays the same).
template <int C, typename WT>
inline void run_tail(size_t cols, const WT* panel, int in, size_t j0, size_t row0,
                     const float* x, size_t ldx, float* y, size_t ldy, const float* init_shared,
                     const float* init_sample, size_t ldi) {
  if (cols == static_cast<size_t>(C)) {
    run_tile<C>(panel, in, j0, row0, x, ldx, y, ldy, init_shared, init_sample, ldi);
    return;
  }
  if constexpr (C > 1)
    run_tail<C - 1>(cols, panel, in, j0, row0, x, ldx, y, ldy, init_shared, init_sample, ldi);
}

template <typename WT>
void linear_panels(const WT* panels, int in, int out_pad, size_t n, const float* x, size_t ldx,
                   float* y, size_t ldy, const float* init_shared, const float* init_sample,
                   size_t ldi) {
  const size_t npanel = static_cast<size_t>(out_pad) / kPanel;
  const size_t panel_stride = static_cast<size_t>(in) * kPanel;
  if (n == 1) {
    size_t p = 0;
    for (; p + kMultiPanels <= npanel; p += kMultiPanels) {
      const size_t row0 = p * kPanel;
      multipanel<kMultiPanels>(panels + p * panel_stride, panel_stride, in, x, y + row0,
                               init_shared ? init_shared + row0 : nullptr,
                               init_sample ? init_sample + row0 : nullptr);
    }
    for (; p < npanel; ++p) {
      const size_t row0 = p * kPanel;
      multipanel<1>(panels + p * panel_stride, panel_stride, in, x, y + row0,
                    init_shared ? init_shared + row0 : nullptr,
                    init_sample ? init_sample + row0 : nullptr);
    }
    return;
  }
  // Panel-outer: a panel (in x kPanel floats) stays in L1/L2 while every column block of
  // the batch passes over it.
  for (size_t p = 0; p < npanel; ++p) {
    const WT* panel = panels + p * panel_stride;
    const size_t row0 = p * kPanel;
    size_t j = 0;
    for (; j + kTileCols <= n; j += kTileCols)
      run_tile<kTileCols>(panel, in, j, row0, x, ldx, y, ldy, init_shared, init_sample, ldi);
    if (j < n)
      run_tail<kTileCols - 1>(n - j, panel, in, j, row0, x, ldx, y, ldy, init_shared, init_sample,
                              ldi);
  }
}

void linear_impl(const float* panels, int in, int out_pad, size_t n, const float* x, size_t ldx,
                 float* y, size_t ldy, const float* init_shared, const float* init_sample,
                 size_t ldi) {
  linear_panels(panels, in, out_pad, n, x, ldx, y, ldy, init_shared, init_sample, ldi);
}

// bf16 weights, emulated (issue 13 item 3): the same loops with wload widening each bf16
// weight to the float it denotes (a 16-bit shift, exact), so every output element is the
// same init-then-FMA-per-k sequence as linear_impl on the widened weights: bit-identical
// to linear_impl on panels holding bf16-rounded floats, on every width.
void linear_bf16_impl(const unsigned short* panels, int in, int out_pad, size_t n, const float* x,
                      size_t ldx, float* y, size_t ldy, const float* init_shared,
                      const float* init_sample, size_t ldi) {
  linear_panels(panels, in, out_pad, n, x, ldx, y, ldy, init_shared, init_sample, ldi);
}

void mish_impl(const float* src, float* dst, size_t count) {
  for (size_t i = 0; i < count; i += kLanes) vstore(dst + i, vmish(vload(src + i)));
}

void relu_impl(const float* src, float* dst, size_t count) {
  for (size_t i = 0; i < count; i += kLanes) vstore(dst + i, vrelu(vload(src + i)));
}
