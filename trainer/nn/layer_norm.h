// nn.LayerNorm over each column (one sample), with its backward: DPPO's `use_layernorm`
// (docs/TRAINER.md, "Networks"). The authors' DIA critics use it: the Q heads after every
// hidden Linear (eps 1e-5), the inner value inside its residual blocks (eps 1e-6).
//
//   y = (x - mean) / sqrt(var + eps) * weight + bias,  var the biased (1/n) variance.
//
// The statistics are taken in double and the normalised value rounded once to T before
// the affine part, exactly as the runtime's kernels::layer_norm does, so the trainer's
// forward and the runtime's give the same bits in float. Same workspace contract as the
// layers of layers.h: outputs and caches are members, reused while the width is unchanged.
#pragma once

#include <cmath>
#include <stdexcept>
#include <string>

#include "runtime/model.h"
#include "trainer/nn/param.h"

namespace dia::nn {

template <typename T>
class LayerNorm {
 public:
  LayerNorm() = default;
  // PyTorch's initialisation: weight 1, bias 0. eps is kept as the float the checkpoint
  // stores (LayerNormWeights), widened, so that a saved and reloaded layer is the same.
  LayerNorm(int width, double eps)
      : weight(Vec<T>::Ones(width)), bias(Vec<T>::Zero(width)), dweight(Vec<T>::Zero(width)),
        dbias(Vec<T>::Zero(width)), eps_(static_cast<double>(static_cast<float>(eps))) {}

  int width() const { return static_cast<int>(weight.size()); }
  double eps() const { return eps_; }

  const Mat<T>& forward(const Mat<T>& x) {
    if (x.rows() != weight.size())
      throw std::invalid_argument("LayerNorm: input has " + std::to_string(x.rows()) + " rows, width is " +
                                  std::to_string(weight.size()));
    const Eigen::Index n = x.rows(), B = x.cols();
    xhat_.resize(n, B);
    inv_.resize(B);
    y_.resize(n, B);
    for (Eigen::Index c = 0; c < B; ++c) {
      double sum = 0.0;
      for (Eigen::Index i = 0; i < n; ++i) sum += static_cast<double>(x(i, c));
      const double mean = sum / static_cast<double>(n);
      double sq = 0.0;
      for (Eigen::Index i = 0; i < n; ++i) {
        const double d = static_cast<double>(x(i, c)) - mean;
        sq += d * d;
      }
      const double inv = 1.0 / std::sqrt(sq / static_cast<double>(n) + eps_);
      inv_(c) = inv;
      for (Eigen::Index i = 0; i < n; ++i) {
        const T h = static_cast<T>((static_cast<double>(x(i, c)) - mean) * inv);
        xhat_(i, c) = h;
        y_(i, c) = h * weight(i) + bias(i);
      }
    }
    return y_;
  }

  // dx = inv (g - mean(g) - xhat mean(g xhat)) with g = dy * weight, per column; the
  // parameter gradients accumulate (dweight += sum dy xhat, dbias += sum dy).
  const Mat<T>& backward(const Mat<T>& dy) {
    if (dy.rows() != xhat_.rows() || dy.cols() != xhat_.cols())
      throw std::logic_error("LayerNorm::backward: gradient shape differs from the last forward");
    const Eigen::Index n = dy.rows(), B = dy.cols();
    dweight += (dy.array() * xhat_.array()).matrix().rowwise().sum();
    dbias += dy.rowwise().sum();
    dx_.resize(n, B);
    for (Eigen::Index c = 0; c < B; ++c) {
      double mg = 0.0, mgh = 0.0;
      for (Eigen::Index i = 0; i < n; ++i) {
        const double g = static_cast<double>(dy(i, c)) * static_cast<double>(weight(i));
        mg += g;
        mgh += g * static_cast<double>(xhat_(i, c));
      }
      mg /= static_cast<double>(n);
      mgh /= static_cast<double>(n);
      for (Eigen::Index i = 0; i < n; ++i) {
        const double g = static_cast<double>(dy(i, c)) * static_cast<double>(weight(i));
        dx_(i, c) = static_cast<T>(inv_(c) * (g - mg - static_cast<double>(xhat_(i, c)) * mgh));
      }
    }
    return dx_;
  }

  void zero_grad() {
    dweight.setZero();
    dbias.setZero();
  }
  void params(ParamList<T>& out, const std::string& prefix) {
    out.push_back({weight.data(), dweight.data(), weight.size(), prefix + ".weight"});
    out.push_back({bias.data(), dbias.data(), bias.size(), prefix + ".bias"});
  }

  LayerNormWeights to_weights() const {
    LayerNormWeights w;
    w.weight.resize(static_cast<size_t>(weight.size()));
    w.bias.resize(static_cast<size_t>(bias.size()));
    for (Eigen::Index i = 0; i < weight.size(); ++i) {
      w.weight[static_cast<size_t>(i)] = static_cast<float>(weight(i));
      w.bias[static_cast<size_t>(i)] = static_cast<float>(bias(i));
    }
    w.eps = static_cast<float>(eps_);
    return w;
  }
  static LayerNorm from_weights(const LayerNormWeights& w) {
    if (w.weight.empty() || w.bias.size() != w.weight.size() || !(w.eps > 0))
      throw std::invalid_argument("LayerNormWeights: weight and bias must have one equal, non-zero size and eps > 0");
    LayerNorm ln(static_cast<int>(w.weight.size()), static_cast<double>(w.eps));
    for (size_t i = 0; i < w.weight.size(); ++i) {
      ln.weight(static_cast<Eigen::Index>(i)) = static_cast<T>(w.weight[i]);
      ln.bias(static_cast<Eigen::Index>(i)) = static_cast<T>(w.bias[i]);
    }
    return ln;
  }

  Vec<T> weight, bias, dweight, dbias;

 private:
  double eps_ = 1e-5;
  Mat<T> xhat_, y_, dx_;
  Eigen::Matrix<double, Eigen::Dynamic, 1> inv_;
};

}  // namespace dia::nn
