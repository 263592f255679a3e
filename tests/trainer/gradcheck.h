// Central finite differences in double for the layer and network tests: the loss is
// L = sum(R .* out) for a fixed random R, so dL/dout = R is what backward receives.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>

#include "trainer/nn/layers.h"

namespace dia::test {

using MatD = nn::Mat<double>;

inline MatD random_mat(int rows, int cols, PhiloxStream& rng, double scale = 1.0) {
  MatD m(rows, cols);
  for (int c = 0; c < cols; ++c)
    for (int r = 0; r < rows; ++r) m(r, c) = scale * rng.normal();
  return m;
}

inline double dot(const MatD& a, const MatD& b) { return (a.array() * b.array()).sum(); }

inline double rel_err(double a, double n) { return std::abs(a - n) / std::max(1.0, std::abs(a) + std::abs(n)); }

// Checks the analytic gradient of every parameter entry (up to max_per_param of them,
// spread over the tensor) against central differences. Returns the worst relative error.
inline double check_param_grads(nn::ParamList<double> params, const std::function<MatD()>& fwd,
                                const std::function<void(const MatD&)>& bwd, const MatD& R,
                                int max_per_param = 64, double h = 1e-6) {
  nn::zero_grad(params);
  fwd();
  bwd(R);
  double worst = 0.0;
  for (auto& p : params) {
    std::vector<double> analytic(p.grad, p.grad + p.size);
    const Eigen::Index stride = std::max<Eigen::Index>(1, p.size / max_per_param);
    for (Eigen::Index i = 0; i < p.size; i += stride) {
      const double v = p.value[i];
      p.value[i] = v + h;
      const double lp = dot(fwd(), R);
      p.value[i] = v - h;
      const double lm = dot(fwd(), R);
      p.value[i] = v;
      const double num = (lp - lm) / (2 * h);
      const double e = rel_err(analytic[i], num);
      worst = std::max(worst, e);
      EXPECT_LT(e, 1e-6) << p.name << "[" << i << "]: analytic " << analytic[i] << " numeric " << num;
    }
  }
  return worst;
}

// Checks dL/dx returned by the backward (dx) against central differences on x.
inline double check_input_grad(MatD& x, const std::function<MatD()>& fwd, const MatD& dx, const MatD& R,
                               double h = 1e-6) {
  double worst = 0.0;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double v = x.data()[i];
    x.data()[i] = v + h;
    const double lp = dot(fwd(), R);
    x.data()[i] = v - h;
    const double lm = dot(fwd(), R);
    x.data()[i] = v;
    const double num = (lp - lm) / (2 * h);
    const double e = rel_err(dx.data()[i], num);
    worst = std::max(worst, e);
    EXPECT_LT(e, 1e-6) << "input[" << i << "]: analytic " << dx.data()[i] << " numeric " << num;
  }
  return worst;
}

}  // namespace dia::test
