// The trainer's matrix products: the three of a Linear layer (trainer/nn/layers.h), y = W x,
// dW += dy x^T and dx = W^T dy. In a DIA_OPENBLAS build (the default) float products above
// kBlasMinMnk multiply-adds go to OpenBLAS's sgemm, on the calling thread: on this
// project's 2-core Xeon it runs the trainer's shapes at 1.36-1.59x Eigen's rate (its AVX-512
// kernels; Eigen's are AVX2 in a portable build, and Eigen's AVX-512 GEMM was no faster:
// docs/TRAINER.md, "Fine-tuning speed"). Smaller products, double products (the gradient
// checks) and builds without OpenBLAS keep Eigen's expressions, so their bits are what they
// were.
//
// Results are deterministic and do not depend on the trainer's thread count: each call runs
// on one thread (OpenBLAS's own threading is switched off at the first call, since the
// trainer splits its batches itself, trainer/nn/replicas.h) with a fixed kernel. The kernel
// is OpenBLAS's choice for the CPU, so bits can differ between CPU families; OPENBLAS_CORETYPE
// (e.g. Haswell) pins one, and -DDIA_OPENBLAS=OFF gives Eigen's CPU-independent products.
#pragma once

#include <Eigen/Core>
#include <string>
#include <type_traits>

namespace dia::nn::blas {

// OpenBLAS's small-matrix path (M N K <= 100^3 on AVX-512 machines) mallocs a buffer on every
// call, which would break the trainer's no-allocation-after-the-first-iteration guarantee
// (tests/finetune, FinetuneAlloc); such products are a negligible share of the FLOPs and stay
// with Eigen.
constexpr double kBlasMinMnk = 100.0 * 100.0 * 100.0;

// True in a DIA_OPENBLAS build.
bool enabled();
// True when a float product of these sizes goes to OpenBLAS.
inline bool routes(Eigen::Index m, Eigen::Index n, Eigen::Index k) {
  return enabled() && static_cast<double>(m) * static_cast<double>(n) * static_cast<double>(k) > kBlasMinMnk;
}
// C = op(A) op(B) + beta C, column-major, on the calling thread (only when routes() holds).
void sgemm(bool trans_a, bool trans_b, Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* a,
           Eigen::Index lda, const float* b, Eigen::Index ldb, float beta, float* c, Eigen::Index ldc);
// "OpenBLAS 0.3.21 ... (core SkylakeX)" or "Eigen": which library computes large products.
std::string describe();

}  // namespace dia::nn::blas

namespace dia::nn {

template <typename T>
using GemmMat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;

// y = W x (y resized).
template <typename T>
void gemm_nn(const GemmMat<T>& W, const GemmMat<T>& x, GemmMat<T>& y) {
  if constexpr (std::is_same_v<T, float>) {
    if (blas::routes(W.rows(), x.cols(), W.cols())) {
      y.resize(W.rows(), x.cols());
      blas::sgemm(false, false, W.rows(), x.cols(), W.cols(), W.data(), W.rows(), x.data(), x.rows(), 0.0f,
                  y.data(), y.rows());
      return;
    }
  }
  y.noalias() = W * x;
}

// dW += dy x^T (dW already has the shape [dy.rows() x x.rows()]).
template <typename T>
void gemm_nt_add(const GemmMat<T>& dy, const GemmMat<T>& x, GemmMat<T>& dW) {
  if constexpr (std::is_same_v<T, float>) {
    if (blas::routes(dy.rows(), x.rows(), dy.cols())) {
      blas::sgemm(false, true, dy.rows(), x.rows(), dy.cols(), dy.data(), dy.rows(), x.data(), x.rows(), 1.0f,
                  dW.data(), dW.rows());
      return;
    }
  }
  dW.noalias() += dy * x.transpose();
}

// dx = W^T dy (dx resized).
template <typename T>
void gemm_tn(const GemmMat<T>& W, const GemmMat<T>& dy, GemmMat<T>& dx) {
  if constexpr (std::is_same_v<T, float>) {
    if (blas::routes(W.cols(), dy.cols(), W.rows())) {
      dx.resize(W.cols(), dy.cols());
      blas::sgemm(true, false, W.cols(), dy.cols(), W.rows(), W.data(), W.rows(), dy.data(), dy.rows(), 0.0f,
                  dx.data(), dx.rows());
      return;
    }
  }
  dx.noalias() = W.transpose() * dy;
}

}  // namespace dia::nn
