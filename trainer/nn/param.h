// The tensors every layer works on (Eigen matrices, one column per sample) and the flat
// parameter view that optimisers, EMA and clipping share (trainer/nn/layers.h).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <string>
#include <vector>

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

}  // namespace dia::nn
