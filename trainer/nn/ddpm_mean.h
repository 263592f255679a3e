// The DDPM posterior mean mu(x_t, eps, t) of one denoising step and its backward (SPEC 3),
// for the trainer's log-probabilities (SPEC 4). The coefficients come from
// runtime/ddpm.h's StepCoefficients, so the sampler and the trainer evaluate one formula:
//   x0 = clip(x0_from_xt[t] x_t - x0_from_eps[t] eps, +-denoised_clip_value)
//   mu = mu_from_x0[t] x0 + mu_from_xt[t] x_t
// Columns are samples, each with its own t.
#pragma once

#include <algorithm>
#include <stdexcept>
#include <vector>

#include "runtime/ddpm.h"
#include "trainer/nn/layers.h"

namespace dia::nn {

template <typename T>
struct DdpmMeanCache {
  std::vector<int> t;
  Mat<T> inside;  // 1 where x0 was not clipped (gradient flows), else 0
};

// x_t, eps [Ta*Da x B]; t has B entries in [0, K). Writes mu (resized to x_t's shape, so
// a caller's buffer is reused) and fills cache (if given) for the backward.
template <typename T>
void ddpm_mean_into(const StepCoefficients& c, const Mat<T>& x_t, const Mat<T>& eps, const std::vector<int>& t,
                    T denoised_clip_value, Mat<T>& mu, DdpmMeanCache<T>* cache = nullptr) {
  const Eigen::Index B = x_t.cols();
  if (eps.rows() != x_t.rows() || eps.cols() != B || static_cast<Eigen::Index>(t.size()) != B)
    throw std::invalid_argument("ddpm_mean: x_t, eps and t shapes disagree");
  mu.resize(x_t.rows(), B);
  if (cache) {
    cache->t = t;
    cache->inside.resize(x_t.rows(), B);
  }
  for (Eigen::Index j = 0; j < B; ++j) {
    const int tj = t[j];
    if (tj < 0 || tj >= static_cast<int>(c.x0_from_xt.size()))
      throw std::invalid_argument("ddpm_mean: t = " + std::to_string(tj) + " out of range");
    const T a = c.x0_from_xt[tj], b = c.x0_from_eps[tj], m0 = c.mu_from_x0[tj], mx = c.mu_from_xt[tj];
    for (Eigen::Index i = 0; i < x_t.rows(); ++i) {
      const T x0_raw = a * x_t(i, j) - b * eps(i, j);
      // Strictly inside the clip range keeps the gradient (torch.clamp's backward passes
      // the gradient where min <= x <= max; the boundary has measure zero).
      const T x0 = std::min(std::max(x0_raw, -denoised_clip_value), denoised_clip_value);
      if (cache) cache->inside(i, j) = (x0_raw >= -denoised_clip_value && x0_raw <= denoised_clip_value) ? T(1) : T(0);
      mu(i, j) = m0 * x0 + mx * x_t(i, j);
    }
  }
}
template <typename T>
Mat<T> ddpm_mean(const StepCoefficients& c, const Mat<T>& x_t, const Mat<T>& eps, const std::vector<int>& t,
                 T denoised_clip_value, DdpmMeanCache<T>* cache = nullptr) {
  Mat<T> mu;
  ddpm_mean_into(c, x_t, eps, t, denoised_clip_value, mu, cache);
  return mu;
}

// Given dL/dmu, writes dL/deps (-> DiffusionMlp::backward) into deps and, if asked, the
// partial dL/dx_t through the explicit x_t argument only (not through the network's input).
template <typename T>
void ddpm_mean_backward_into(const StepCoefficients& c, const DdpmMeanCache<T>& cache, const Mat<T>& dmu,
                             Mat<T>& deps, Mat<T>* dx_t = nullptr) {
  const Eigen::Index B = dmu.cols();
  deps.resize(dmu.rows(), B);
  if (dx_t) dx_t->resize(dmu.rows(), B);
  for (Eigen::Index j = 0; j < B; ++j) {
    const int tj = cache.t[j];
    const T a = c.x0_from_xt[tj], b = c.x0_from_eps[tj], m0 = c.mu_from_x0[tj], mx = c.mu_from_xt[tj];
    for (Eigen::Index i = 0; i < dmu.rows(); ++i) {
      const T dx0 = m0 * dmu(i, j) * cache.inside(i, j);
      deps(i, j) = -b * dx0;
      if (dx_t) (*dx_t)(i, j) = a * dx0 + mx * dmu(i, j);
    }
  }
}
template <typename T>
Mat<T> ddpm_mean_backward(const StepCoefficients& c, const DdpmMeanCache<T>& cache, const Mat<T>& dmu,
                          Mat<T>* dx_t = nullptr) {
  Mat<T> deps;
  ddpm_mean_backward_into(c, cache, dmu, deps, dx_t);
  return deps;
}

}  // namespace dia::nn
