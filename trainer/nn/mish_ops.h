// Mish and its derivative as single Eigen functors (issue 10): one exp per element.
//
// Act<T> used to write Mish as a lazy Eigen expression tree (e = exp(min(x, 20)),
// n = e (e + 2), tanh(softplus(x)) = n / (n + 2), sigmoid = e / (e + 1)). Eigen does not
// share subexpressions, so every use of e re-evaluated the exp: 4 exps per element in the
// forward and 14 in the backward, and the backward of the critics' Mish layers cost as
// much as their GEMMs (perf on dia_bench_finetune, DIA critics stage). These functors do
// exactly the same operations in the same order, with Eigen's own packet and scalar
// functions (the ones the expression tree called), so the results are the same bits;
// tests/trainer checks that against the expression form, including the scalar tail
// elements that Eigen evaluates outside whole packets.
#pragma once

#include <Eigen/Core>

namespace dia::nn {

// y = mish(x) = x tanh(softplus(x)) = x n / (n + 2), n = e (e + 2), e = exp(min(x, 20)).
template <typename T>
struct MishOp {
  T operator()(const T& x) const {
    const T e = Eigen::internal::scalar_exp_op<T>()(Eigen::internal::scalar_min_op<T, T>()(x, T(20)));
    const T n = e * (e + T(2));
    return x * n / (n + T(2));
  }
  template <typename Packet>
  Packet packetOp(const Packet& x) const {
    using namespace Eigen::internal;
    const Packet e = scalar_exp_op<T>().packetOp(scalar_min_op<T, T>().packetOp(x, pset1<Packet>(T(20))));
    const Packet n = pmul(e, padd(e, pset1<Packet>(T(2))));
    return pdiv(pmul(x, n), padd(n, pset1<Packet>(T(2))));
  }
};

// dx = dy (tsp + x (1 - tsp^2) sigmoid(x)), tsp = n / (n + 2), sigmoid = e / (e + 1).
template <typename T>
struct MishGradOp {
  T operator()(const T& dy, const T& x) const {
    const T e = Eigen::internal::scalar_exp_op<T>()(Eigen::internal::scalar_min_op<T, T>()(x, T(20)));
    const T n = e * (e + T(2));
    const T tsp = n / (n + T(2));
    const T sig = e / (e + T(1));
    return dy * (tsp + x * (T(1) - tsp * tsp) * sig);
  }
  template <typename Packet>
  Packet packetOp(const Packet& dy, const Packet& x) const {
    using namespace Eigen::internal;
    const Packet one = pset1<Packet>(T(1)), two = pset1<Packet>(T(2));
    const Packet e = scalar_exp_op<T>().packetOp(scalar_min_op<T, T>().packetOp(x, pset1<Packet>(T(20))));
    const Packet n = pmul(e, padd(e, two));
    const Packet tsp = pdiv(n, padd(n, two));
    const Packet sig = pdiv(e, padd(e, one));
    return pmul(dy, padd(tsp, pmul(pmul(x, psub(one, pmul(tsp, tsp))), sig)));
  }
};

}  // namespace dia::nn

namespace Eigen::internal {
template <typename T>
struct functor_traits<dia::nn::MishOp<T>> {
  enum { Cost = functor_traits<scalar_exp_op<T>>::Cost + 6 * NumTraits<T>::MulCost,
         PacketAccess = packet_traits<T>::HasExp && packet_traits<T>::HasDiv && packet_traits<T>::HasMin };
};
template <typename T>
struct functor_traits<dia::nn::MishGradOp<T>> {
  enum { Cost = functor_traits<scalar_exp_op<T>>::Cost + 12 * NumTraits<T>::MulCost,
         PacketAccess = packet_traits<T>::HasExp && packet_traits<T>::HasDiv && packet_traits<T>::HasMin };
};
}  // namespace Eigen::internal
