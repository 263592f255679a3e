// Batched layers with backward passes (SPEC 2). Every tensor is an Eigen matrix with one
// column per sample, so a minibatch is one GEMM per layer. Templated on the scalar: float
// for training, double for the finite-difference gradient checks (tests/trainer).
//
// Contract of every layer: forward() caches what backward() needs (so call backward once
// after the forward whose gradient you want); backward(dy) returns dL/dx and ADDS the
// parameter gradients into the layer's grad buffers (zero_grad() clears them), as
// PyTorch's autograd accumulates into .grad.
//
// Workspaces (issue 10): every forward output, cached input and backward result is a
// member matrix that forward/backward overwrite, and the returned references point at
// them (valid until the next call of the same layer). Eigen reallocates a matrix only when
// its size changes, so a network fed the same batch width every minibatch does no heap
// allocation after the first. Products are written straight into those members
// (trainer/nn/gemm.h: OpenBLAS for the large ones, else Eigen with .noalias()); Eigen's GEMM
// packs its operands into blocks that it would heap-allocate above
// EIGEN_STACK_ALLOCATION_LIMIT, which trainer/CMakeLists.txt raises for that reason.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "runtime/model.h"
#include "runtime/rng.h"
#include "runtime/time_embedding.h"
#include "trainer/nn/gemm.h"
#include "trainer/nn/layer_norm.h"
#include "trainer/nn/mish_ops.h"
#include "trainer/nn/param.h"

namespace dia::nn {

// y = W x + b (PyTorch nn.Linear; W is [out x in]).
template <typename T>
class Linear {
 public:
  Linear() = default;
  Linear(int in, int out) : W(Mat<T>::Zero(out, in)), b(Vec<T>::Zero(out)),
                            dW(Mat<T>::Zero(out, in)), db(Vec<T>::Zero(out)) {}

  int in() const { return static_cast<int>(W.cols()); }
  int out() const { return static_cast<int>(W.rows()); }

  // PyTorch's default nn.Linear initialisation: W and b uniform in +-1/sqrt(fan_in)
  // (kaiming_uniform with a = sqrt(5) reduces to this bound). Draw order: W row-major
  // (row o, then column i), then b.
  void init_pytorch(PhiloxStream& rng) {
    const double bound = 1.0 / std::sqrt(static_cast<double>(in()));
    for (int o = 0; o < out(); ++o)
      for (int i = 0; i < in(); ++i) W(o, i) = static_cast<T>((2.0 * rng.uniform() - 1.0) * bound);
    for (int o = 0; o < out(); ++o) b(o) = static_cast<T>((2.0 * rng.uniform() - 1.0) * bound);
  }

  // Caches a copy of x for backward (x may be a temporary).
  const Mat<T>& forward(const Mat<T>& x) {
    check_input(x);
    x_ = x;
    x_in_.p = &x_;
    return affine(x);
  }
  // Caches only a reference: for an x that is another layer's workspace (the networks pass
  // the previous layer's output, which nothing overwrites before this layer's backward).
  // Saves a copy of the whole batch per layer (issue 10). x must outlive the backward.
  const Mat<T>& forward_ref(const Mat<T>& x) {
    check_input(x);
    x_in_.p = &x;
    return affine(x);
  }
  const Mat<T>& backward(const Mat<T>& dy) {
    if (!x_in_.p) throw std::logic_error("Linear::backward before forward");
    gemm_nt_add(dy, *x_in_.p, dW);  // dW += dy x^T
    db += dy.rowwise().sum();
    gemm_tn(W, dy, dx_);  // dx = W^T dy
    return dx_;
  }
  void zero_grad() { dW.setZero(); db.setZero(); }
  void params(ParamList<T>& out, const std::string& prefix) {
    out.push_back({W.data(), dW.data(), W.size(), prefix + ".weight"});
    out.push_back({b.data(), db.data(), b.size(), prefix + ".bias"});
  }

  // Checkpoint form: LinearWeights is row-major [out x in] like PyTorch's state_dict.
  LinearWeights to_weights() const {
    LinearWeights w;
    w.in = in();
    w.out = out();
    w.weight.resize(static_cast<size_t>(w.in) * w.out);
    w.bias.resize(w.out);
    for (int o = 0; o < w.out; ++o) {
      for (int i = 0; i < w.in; ++i) w.weight[static_cast<size_t>(o) * w.in + i] = static_cast<float>(W(o, i));
      w.bias[o] = static_cast<float>(b(o));
    }
    return w;
  }
  static Linear from_weights(const LinearWeights& w) {
    if (w.in <= 0 || w.out <= 0 || w.weight.size() != static_cast<size_t>(w.in) * w.out ||
        w.bias.size() != static_cast<size_t>(w.out))
      throw std::invalid_argument("LinearWeights: inconsistent shape (in " + std::to_string(w.in) +
                                  ", out " + std::to_string(w.out) + ")");
    Linear l(w.in, w.out);
    for (int o = 0; o < w.out; ++o) {
      for (int i = 0; i < w.in; ++i) l.W(o, i) = static_cast<T>(w.weight[static_cast<size_t>(o) * w.in + i]);
      l.b(o) = static_cast<T>(w.bias[o]);
    }
    return l;
  }

  Mat<T> W;
  Vec<T> b;
  Mat<T> dW;
  Vec<T> db;

 private:
  void check_input(const Mat<T>& x) const {
    if (x.rows() != W.cols())
      throw std::invalid_argument("Linear: input has " + std::to_string(x.rows()) +
                                  " rows, layer expects " + std::to_string(W.cols()));
  }
  const Mat<T>& affine(const Mat<T>& x) {
    gemm_nn(W, x, y_);  // y = W x
    y_.colwise() += b;
    return y_;
  }
  Mat<T> x_, y_, dx_;
  InputRef<T> x_in_;  // what backward differentiates against: x_ or the caller's matrix
};

// Mish: x tanh(softplus(x)) (SPEC 2). softplus is evaluated as PyTorch does, linear above 20.
template <typename T>
inline T softplus(T x) { return x > T(20) ? x : std::log1p(std::exp(x)); }
template <typename T>
inline T mish(T x) { return x * std::tanh(softplus(x)); }
// d/dx mish = tanh(sp) + x sech^2(sp) sigmoid(x).
template <typename T>
inline T mish_grad(T x) {
  const T tsp = std::tanh(softplus(x));
  const T sig = T(1) / (T(1) + std::exp(-x));
  return tsp + x * (T(1) - tsp * tsp) * sig;
}

// Elementwise activation layer: DPPO's activation_dict (Mish, ReLU, ELU, GELU, Tanh,
// Softplus). Mish and ReLU, the actors' activations, have vectorised paths; the others
// (critics: Tanh in the authors' Q, docs/FINETUNE.md; imported networks) are evaluated
// element by element with the runtime's formulas (runtime/kernels.cpp scalar_act), so the
// trainer's forward and the runtime's agree.
// Mish is evaluated from exp alone: with e = exp(x) and n = e (e + 2),
// tanh(softplus(x)) = n / (n + 2) and sigmoid(x) = e / (1 + e). x is capped at 20 inside
// the exp (float overflow); there tanh(softplus(x)) is 1 to working precision, as in
// PyTorch's softplus threshold. The functors of mish_ops.h evaluate it with one
// vectorised exp per element.
template <typename T>
class Act {
 public:
  explicit Act(Activation kind = Activation::kMish) : kind_(kind) {}
  Activation kind() const { return kind_; }
  // Caches a copy of x for backward where the derivative needs x (Mish, GELU, Softplus);
  // ReLU, ELU and Tanh need only their output.
  const Mat<T>& forward(const Mat<T>& x) {
    if (needs_input()) {
      x_ = x;
      x_in_.p = &x_;
    }
    return apply(x);
  }
  // Caches only a reference to x (as Linear::forward_ref): x must outlive the backward.
  const Mat<T>& forward_ref(const Mat<T>& x) {
    x_in_.p = &x;
    return apply(x);
  }
  const Mat<T>& backward(const Mat<T>& dy) {
    if (needs_input() && !x_in_.p) throw std::logic_error("Act::backward before forward");
    switch (kind_) {
      case Activation::kMish:
        // d/dx mish = tsp + x (1 - tsp^2) sigmoid(x), tsp = tanh(softplus(x)) (mish_ops.h).
        dx_ = dy.binaryExpr(*x_in_.p, MishGradOp<T>());
        break;
      case Activation::kReLU:
        // Gradient 0 at x <= 0 (PyTorch's convention at exactly 0); y = max(x, 0) is > 0
        // exactly where x is.
        dx_ = (dy.array() * (y_.array() > T(0)).template cast<T>()).matrix();
        break;
      case Activation::kTanh:
        dx_ = (dy.array() * (T(1) - y_.array().square())).matrix();
        break;
      case Activation::kELU:  // y = x (x > 0), expm1(x) else: dy/dx = 1 or y + 1
        dx_ = dy.binaryExpr(y_, [](T g, T y) { return y > T(0) ? g : g * (y + T(1)); });
        break;
      case Activation::kGELU:  // 0.5 (1 + erf(x / sqrt 2)) + x phi(x)
        dx_ = dy.binaryExpr(*x_in_.p, [](T g, T x) {
          const T cdf = T(0.5) * (T(1) + std::erf(x * T(0.70710678118654752)));
          const T pdf = std::exp(T(-0.5) * x * x) * T(0.39894228040143268);
          return g * (cdf + x * pdf);
        });
        break;
      case Activation::kSoftplus:  // sigmoid(x); linear (slope 1) above PyTorch's threshold 20
        dx_ = dy.binaryExpr(*x_in_.p, [](T g, T x) { return x > T(20) ? g : g / (T(1) + std::exp(-x)); });
        break;
    }
    return dx_;
  }

 private:
  bool needs_input() const {
    return kind_ == Activation::kMish || kind_ == Activation::kGELU || kind_ == Activation::kSoftplus;
  }
  const Mat<T>& apply(const Mat<T>& x) {
    switch (kind_) {
      case Activation::kMish:
        // One fused functor (trainer/nn/mish_ops.h): one exp per element, the same bits as
        // the expression e = exp(min(x, 20)), n = e (e + 2), y = x n / (n + 2).
        y_ = x.unaryExpr(MishOp<T>());
        break;
      case Activation::kReLU:
        y_ = x.cwiseMax(T(0));
        break;
      case Activation::kTanh:
        y_ = x.unaryExpr([](T v) { return std::tanh(v); });
        break;
      case Activation::kELU:
        y_ = x.unaryExpr([](T v) { return v > T(0) ? v : std::expm1(v); });
        break;
      case Activation::kGELU:
        y_ = x.unaryExpr([](T v) { return T(0.5) * v * (T(1) + std::erf(v * T(0.70710678118654752))); });
        break;
      case Activation::kSoftplus:
        y_ = x.unaryExpr([](T v) { return v > T(20) ? v : std::log1p(std::exp(v)); });
        break;
    }
    return y_;
  }

  Activation kind_;
  Mat<T> x_, y_, dx_;
  InputRef<T> x_in_;
};

// DPPO's SinusoidalPosEmb (SPEC 2), the runtime's definition (runtime/time_embedding.h)
// so that both evaluate it bit for bit alike: in double, rounded once to T, one column
// per t. Writes into e (resized to dim x t.size()), so a caller's buffer is reused.
template <typename T>
inline void sinusoidal_embedding_into(const std::vector<int>& t, int dim, Mat<T>& e) {
  if (dim < 4 || dim % 2 != 0)
    throw std::invalid_argument("time_dim must be even and >= 4, got " + std::to_string(dim));
  e.resize(dim, static_cast<Eigen::Index>(t.size()));
  for (size_t c = 0; c < t.size(); ++c)
    dia::sinusoidal_embedding(t[c], dim, [&](int k, double v) { e(k, c) = static_cast<T>(v); });
}
template <typename T>
inline Mat<T> sinusoidal_embedding(const std::vector<int>& t, int dim) {
  Mat<T> e;
  sinusoidal_embedding_into(t, dim, e);
  return e;
}

// Time embedding of the DiffusionMLP: sinusoid(d) -> Linear(d, 2d) -> Mish -> Linear(2d, d).
// t is discrete, so backward returns nothing and only accumulates parameter gradients.
template <typename T>
class TimeMlp {
 public:
  TimeMlp() = default;
  explicit TimeMlp(int dim) : fc1(dim, 2 * dim), fc2(2 * dim, dim), act_(Activation::kMish), dim_(dim) {}
  int dim() const { return dim_; }
  void init_pytorch(PhiloxStream& rng) { fc1.init_pytorch(rng); fc2.init_pytorch(rng); }
  const Mat<T>& forward(const std::vector<int>& t) {
    sinusoidal_embedding_into(t, dim_, emb_);
    return fc2.forward_ref(act_.forward_ref(fc1.forward_ref(emb_)));
  }
  void backward(const Mat<T>& dy) { fc1.backward(act_.backward(fc2.backward(dy))); }
  void zero_grad() { fc1.zero_grad(); fc2.zero_grad(); }
  void params(ParamList<T>& out, const std::string& prefix) {
    fc1.params(out, prefix + ".fc1");
    fc2.params(out, prefix + ".fc2");
  }
  Linear<T> fc1, fc2;

 private:
  Act<T> act_;
  int dim_ = 0;
  Mat<T> emb_;
};

// DPPO's TwoLayerPreActivationResNetLinear: y = x + L2(act(L1(act(x)))) (SPEC 2); with
// use_layernorm y = x + L2(act(N2(L1(act(N1(x)))))), N1 and N2 LayerNorms of eps 1e-6
// (layer_norm.h; DPPO's block uses that eps, its plain MLP PyTorch's default 1e-5).
template <typename T>
class ResidualBlock {
 public:
  static constexpr double kNormEps = 1e-6;
  ResidualBlock() = default;
  ResidualBlock(int hidden, Activation act, bool use_layernorm = false)
      : l1(hidden, hidden), l2(hidden, hidden), a1_(act), a2_(act), norms_(use_layernorm) {
    if (norms_) {
      n1 = LayerNorm<T>(hidden, kNormEps);
      n2 = LayerNorm<T>(hidden, kNormEps);
    }
  }
  bool has_norms() const { return norms_; }
  void init_pytorch(PhiloxStream& rng) { l1.init_pytorch(rng); l2.init_pytorch(rng); }
  const Mat<T>& forward(const Mat<T>& x) { return run(x, false); }
  // As forward, caching only a reference to x (Linear::forward_ref's rule).
  const Mat<T>& forward_ref(const Mat<T>& x) { return run(x, true); }
  const Mat<T>& backward(const Mat<T>& dy) {
    const Mat<T>* g = &a2_.backward(l2.backward(dy));
    if (norms_) g = &n2.backward(*g);
    g = &a1_.backward(l1.backward(*g));
    if (norms_) g = &n1.backward(*g);
    dx_ = *g + dy;
    return dx_;
  }
  void zero_grad() {
    l1.zero_grad();
    l2.zero_grad();
    if (norms_) {
      n1.zero_grad();
      n2.zero_grad();
    }
  }
  // Linear parameters first, then the norms: a network without norms keeps its order.
  void params(ParamList<T>& out, const std::string& prefix) {
    l1.params(out, prefix + ".l1");
    l2.params(out, prefix + ".l2");
    if (norms_) {
      n1.params(out, prefix + ".norm1");
      n2.params(out, prefix + ".norm2");
    }
  }
  Linear<T> l1, l2;
  LayerNorm<T> n1, n2;  // only with use_layernorm

 private:
  const Mat<T>& run(const Mat<T>& x, bool ref) {
    // The first activation copies x unless it may keep a reference: to the caller's x
    // (forward_ref) or to N1's output, a member.
    const Mat<T>* h = norms_ ? &a1_.forward_ref(n1.forward(x)) : (ref ? &a1_.forward_ref(x) : &a1_.forward(x));
    h = &l1.forward_ref(*h);
    if (norms_) h = &n2.forward(*h);
    y_ = x + l2.forward_ref(a2_.forward_ref(*h));
    return y_;
  }
  Act<T> a1_, a2_;
  bool norms_ = false;
  Mat<T> y_, dx_;
};

}  // namespace dia::nn
