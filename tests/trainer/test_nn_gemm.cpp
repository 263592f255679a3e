// The trainer's matrix products (trainer/nn/gemm.h): OpenBLAS for the large float ones in a
// DIA_OPENBLAS build, Eigen otherwise. Each form against a double-precision product, small
// products with Eigen's bits, and the same bits from concurrent callers (the trainer's pool
// runs products on two threads at once).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <thread>

#include "trainer/nn/gemm.h"

namespace dia::test {
namespace {

using MatF = nn::GemmMat<float>;
using MatD = nn::GemmMat<double>;

// max |got - want| / (sum over the inner dimension of |a||b|): the error of a float product
// in units of its own rounding scale.
double scaled_error(const MatF& got, const MatD& want, const MatD& scale) {
  double e = 0;
  for (Eigen::Index i = 0; i < want.size(); ++i)
    e = std::max(e, std::abs(static_cast<double>(got.data()[i]) - want.data()[i]) / scale.data()[i]);
  return e;
}

struct Shape {
  int m, n, k;
};
// Both sides of kBlasMinMnk (1e6): the paper's Avoid chunk (512 x 1563 x 512), a Q head's
// minibatch (256 x 64 x 256), an output layer (8 x 1563 x 512 = 6.4e6), and small ones.
const Shape kShapes[] = {{512, 1563, 512}, {256, 64, 256}, {8, 1563, 512}, {1, 64, 256}, {37, 19, 53}, {100, 100, 100}};

TEST(NnGemm, EveryFormMatchesADoubleProduct) {
  for (const Shape s : kShapes) {
    const MatF W = MatF::Random(s.m, s.k), x = MatF::Random(s.k, s.n), dy = MatF::Random(s.m, s.n);
    const MatD Wd = W.cast<double>(), xd = x.cast<double>(), dyd = dy.cast<double>();
    MatF y = MatF::Constant(s.m, s.n, std::numeric_limits<float>::quiet_NaN());  // overwritten, never read
    nn::gemm_nn(W, x, y);
    EXPECT_LT(scaled_error(y, Wd * xd, Wd.cwiseAbs() * xd.cwiseAbs()), 1e-6) << s.m << "x" << s.n << "x" << s.k;

    const MatF dW0 = MatF::Random(s.m, s.k);
    MatF dW = dW0;  // accumulated into
    nn::gemm_nt_add(dy, x, dW);  // dy [m x n], x [k x n]: dW [m x k] += dy x^T
    const MatD dWd = dW0.cast<double>() + dyd * xd.transpose();
    EXPECT_LT(scaled_error(dW, dWd, dW0.cast<double>().cwiseAbs() + dyd.cwiseAbs() * xd.transpose().cwiseAbs()), 1e-6)
        << s.m << "x" << s.n << "x" << s.k;

    MatF dx = MatF::Constant(s.k, s.n, std::numeric_limits<float>::quiet_NaN());
    nn::gemm_tn(W, dy, dx);
    EXPECT_LT(scaled_error(dx, Wd.transpose() * dyd, Wd.transpose().cwiseAbs() * dyd.cwiseAbs()), 1e-6)
        << s.m << "x" << s.n << "x" << s.k;
  }
}

// Products at or under the threshold, and every product in a build without OpenBLAS, are
// Eigen's expressions: their bits are the ones the trainer had before gemm.h.
TEST(NnGemm, SmallProductsKeepEigensBits) {
  for (const Shape s : kShapes) {
    if (nn::blas::routes(s.m, s.n, s.k)) continue;
    const MatF W = MatF::Random(s.m, s.k), x = MatF::Random(s.k, s.n);
    MatF y, ref;
    nn::gemm_nn(W, x, y);
    ref.noalias() = W * x;
    EXPECT_EQ(0, std::memcmp(y.data(), ref.data(), sizeof(float) * ref.size())) << s.m << "x" << s.n << "x" << s.k;
  }
  EXPECT_FALSE(nn::blas::routes(100, 100, 100));  // 1e6 itself: OpenBLAS's small path
  EXPECT_FALSE(nn::blas::routes(0, 1563, 512));
  EXPECT_EQ(nn::blas::routes(512, 1563, 512), nn::blas::enabled());
#ifdef DIA_TEST_EXPECT_OPENBLAS
  EXPECT_TRUE(nn::blas::enabled());
  EXPECT_NE(nn::blas::describe().find("OpenBLAS"), std::string::npos) << nn::blas::describe();
#endif
}

// Two threads multiplying at once (the trainer's chunks) get the bits one thread gets.
TEST(NnGemm, ConcurrentCallersGetTheSameBits) {
  const MatF W = MatF::Random(512, 512), x = MatF::Random(512, 1563);
  MatF ref;
  nn::gemm_nn(W, x, ref);
  MatF a, b;
  std::thread ta([&] { for (int r = 0; r < 5; ++r) nn::gemm_nn(W, x, a); });
  std::thread tb([&] { for (int r = 0; r < 5; ++r) nn::gemm_nn(W, x, b); });
  ta.join();
  tb.join();
  EXPECT_EQ(0, std::memcmp(a.data(), ref.data(), sizeof(float) * ref.size()));
  EXPECT_EQ(0, std::memcmp(b.data(), ref.data(), sizeof(float) * ref.size()));
}

}  // namespace
}  // namespace dia::test
