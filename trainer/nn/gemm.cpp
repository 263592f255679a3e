#include "trainer/nn/gemm.h"

#include <stdexcept>

#ifdef DIA_OPENBLAS
// OpenBLAS's C interface, declared here rather than through cblas.h, whose directory depends
// on the installed flavour (pthread, openmp or serial). The enum values are CBLAS's.
extern "C" {
void cblas_sgemm(int order, int trans_a, int trans_b, int m, int n, int k, float alpha, const float* a, int lda,
                 const float* b, int ldb, float beta, float* c, int ldc);
void openblas_set_num_threads(int n);
char* openblas_get_config(void);
char* openblas_get_corename(void);
}
#endif

namespace dia::nn::blas {

bool enabled() {
#ifdef DIA_OPENBLAS
  return true;
#else
  return false;
#endif
}

#ifdef DIA_OPENBLAS
namespace {
constexpr int kColMajor = 102, kNoTrans = 111, kTrans = 112;  // CBLAS_ORDER, CBLAS_TRANSPOSE

// Once per process, before the first product: every call runs on its caller's thread, so a
// product's bits cannot depend on how many threads OpenBLAS would have used, and the
// trainer's own threads are not oversubscribed. (It is a process-wide setting: a host
// program using the same OpenBLAS for its own work gets one thread too.)
void single_threaded_once() {
  static const bool done = [] {
    openblas_set_num_threads(1);
    return true;
  }();
  (void)done;
}

int as_int(Eigen::Index v) {
  if (v < 0 || v > 0x7fffffff) throw std::length_error("nn::blas::sgemm: dimension does not fit BLAS's int");
  return static_cast<int>(v);
}
}  // namespace

void sgemm(bool trans_a, bool trans_b, Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* a,
           Eigen::Index lda, const float* b, Eigen::Index ldb, float beta, float* c, Eigen::Index ldc) {
  single_threaded_once();
  cblas_sgemm(kColMajor, trans_a ? kTrans : kNoTrans, trans_b ? kTrans : kNoTrans, as_int(m), as_int(n), as_int(k),
              1.0f, a, as_int(lda), b, as_int(ldb), beta, c, as_int(ldc));
}

std::string describe() {
  return std::string(openblas_get_config()) + " (core " + openblas_get_corename() + ")";
}
#else
void sgemm(bool, bool, Eigen::Index, Eigen::Index, Eigen::Index, const float*, Eigen::Index, const float*,
           Eigen::Index, float, float*, Eigen::Index) {
  throw std::logic_error("nn::blas::sgemm: this build has no OpenBLAS (DIA_OPENBLAS off)");
}

std::string describe() { return "Eigen " + std::to_string(EIGEN_WORLD_VERSION) + "." +
                                std::to_string(EIGEN_MAJOR_VERSION) + "." + std::to_string(EIGEN_MINOR_VERSION); }
#endif

}  // namespace dia::nn::blas
