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
#include "trainer/nn/mish_ops.h"

namespace dia::nn {

template <typename T>
using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;  // column-major; col = sample
template <typename T>
using Vec = Eigen::Matrix<T, Eigen::Dynamic, 1>;

// One parameter tensor seen as a flat array, with its gradient: the view every optimiser,
// the EMA and the gradient clipper work on, whatever the network. The pointers refer to
// the owning layer's Eigen storage, so collect the list after the network has its final
// shape and do not copy/move the network afterwards (collect again from the copy).
template <typename T>
struct ParamRef {
  T* value = nullptr;
  T* grad = nullptr;
  Eigen::Index size = 0;
  std::string name;  // e.g. "mlp.layers.0.weight", for messages
};
template <typename T>
using ParamList = std::vector<ParamRef<T>>;

template <typename T>
inline Eigen::Index param_count(const ParamList<T>& params) {
  Eigen::Index n = 0;
  for (const auto& p : params) n += p.size;
  return n;
}
template <typename T>
inline void zero_grad(const ParamList<T>& params) {
  for (const auto& p : params) std::fill(p.grad, p.grad + p.size, T(0));
}

// The input a layer's backward needs, as a pointer to the cached copy or to the caller's
// matrix. A copied layer (Replicas copies whole networks) starts without one: its pointer
// would refer to the original's storage.
template <typename T>
struct InputRef {
  const Mat<T>* p = nullptr;
  InputRef() = default;
  InputRef(const InputRef&) {}
  InputRef& operator=(const InputRef&) {
    p = nullptr;
    return *this;
  }
};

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

// Elementwise activation layer (Mish or ReLU).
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
  // Mish caches a copy of x for backward; ReLU needs only its output (x > 0 iff y > 0).
  const Mat<T>& forward(const Mat<T>& x) {
    if (kind_ == Activation::kMish) {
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
    if (kind_ == Activation::kMish) {
      if (!x_in_.p) throw std::logic_error("Act::backward before forward");
      // d/dx mish = tsp + x (1 - tsp^2) sigmoid(x), tsp = tanh(softplus(x)) (mish_ops.h).
      dx_ = dy.binaryExpr(*x_in_.p, MishGradOp<T>());
    } else {
      // ReLU: gradient 0 at x <= 0 (PyTorch's convention at exactly 0); y = max(x, 0) is
      // > 0 exactly where x is.
      dx_ = (dy.array() * (y_.array() > T(0)).template cast<T>()).matrix();
    }
    return dx_;
  }

 private:
  const Mat<T>& apply(const Mat<T>& x) {
    if (kind_ == Activation::kMish) {
      // One fused functor (trainer/nn/mish_ops.h): one exp per element, the same bits as
      // the expression e = exp(min(x, 20)), n = e (e + 2), y = x n / (n + 2).
      y_ = x.unaryExpr(MishOp<T>());
    } else {
      y_ = x.cwiseMax(T(0));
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

// DPPO's TwoLayerPreActivationResNetLinear: y = x + L2(act(L1(act(x)))) (SPEC 2).
template <typename T>
class ResidualBlock {
 public:
  ResidualBlock() = default;
  ResidualBlock(int hidden, Activation act) : l1(hidden, hidden), l2(hidden, hidden), a1_(act), a2_(act) {}
  void init_pytorch(PhiloxStream& rng) { l1.init_pytorch(rng); l2.init_pytorch(rng); }
  const Mat<T>& forward(const Mat<T>& x) {
    y_ = x + l2.forward_ref(a2_.forward_ref(l1.forward_ref(a1_.forward(x))));
    return y_;
  }
  // As forward, caching only a reference to x (Linear::forward_ref's rule).
  const Mat<T>& forward_ref(const Mat<T>& x) {
    y_ = x + l2.forward_ref(a2_.forward_ref(l1.forward_ref(a1_.forward_ref(x))));
    return y_;
  }
  const Mat<T>& backward(const Mat<T>& dy) {
    dx_ = a1_.backward(l1.backward(a2_.backward(l2.backward(dy)))) + dy;
    return dx_;
  }
  void zero_grad() { l1.zero_grad(); l2.zero_grad(); }
  void params(ParamList<T>& out, const std::string& prefix) {
    l1.params(out, prefix + ".l1");
    l2.params(out, prefix + ".l2");
  }
  Linear<T> l1, l2;

 private:
  Act<T> a1_, a2_;
  Mat<T> y_, dx_;
};

}  // namespace dia::nn
