// Finite-difference gradient checks (double) for every layer, every network of SPEC 2 and
// the DDPM mean helper; initialisation bounds; checkpoint-weight round trips.
#include <gtest/gtest.h>

#include <cstring>
#include <utility>

#include "gradcheck.h"
#include "runtime/ddpm.h"
#include "trainer/nn/ddpm_mean.h"
#include "trainer/nn/layers.h"
#include "trainer/nn/networks.h"

namespace dia::test {
namespace {

using nn::Mat;
using nn::Vec;

namespace {
// Parameter and input gradients of a one-input, one-output network (forward, backward,
// params, in_dim) against finite differences, on 5 random columns.
template <class Net>
void check_network_grads(Net& m, PhiloxStream& rng) {
  MatD x = random_mat(m.in_dim(), 5, rng), R = random_mat(1, 5, rng);
  auto fwd = [&] { return MatD(m.forward(x)); };
  check_param_grads(m.params(), fwd, [&](const MatD& r) { m.backward(r); }, R);
  fwd();
  const MatD dx = m.backward(R);
  check_input_grad(x, fwd, dx, R);
}
}  // namespace

TEST(NnLinear, GradientsMatchFiniteDifferences) {
  PhiloxStream rng(1);
  nn::Linear<double> l(5, 3);
  l.init_pytorch(rng);
  MatD x = random_mat(5, 4, rng), R = random_mat(3, 4, rng);
  nn::ParamList<double> p;
  l.params(p, "lin");
  auto fwd = [&] { return MatD(l.forward(x)); };
  check_param_grads(p, fwd, [&](const MatD& r) { l.backward(r); }, R);
  l.forward(x);
  const MatD dx = l.backward(R);
  check_input_grad(x, fwd, dx, R);
}

TEST(NnLinear, BackwardAccumulatesUntilZeroGrad) {
  PhiloxStream rng(2);
  nn::Linear<double> l(3, 2);
  l.init_pytorch(rng);
  const MatD x = random_mat(3, 2, rng), R = random_mat(2, 2, rng);
  l.forward(x);
  l.backward(R);
  const MatD once = l.dW;
  l.forward(x);
  l.backward(R);
  EXPECT_NEAR((l.dW - 2 * once).norm(), 0.0, 1e-12);
  l.zero_grad();
  EXPECT_EQ(l.dW.norm(), 0.0);
}

TEST(NnLinear, PytorchInitBoundsAndDeterminism) {
  PhiloxStream a(7), b(7);
  nn::Linear<float> l1(100, 50), l2(100, 50);
  l1.init_pytorch(a);
  l2.init_pytorch(b);
  const float bound = 1.0f / 10.0f;
  EXPECT_LE(l1.W.cwiseAbs().maxCoeff(), bound);
  EXPECT_LE(l1.b.cwiseAbs().maxCoeff(), bound);
  EXPECT_GT(l1.W.cwiseAbs().maxCoeff(), 0.9f * bound);  // really spans the range
  EXPECT_NEAR(l1.W.mean(), 0.0f, 0.01f);
  EXPECT_EQ(l1.W, l2.W);
  // Uniform on [-B, B] has variance B^2/3.
  const float var = (l1.W.array() - l1.W.mean()).square().mean();
  EXPECT_NEAR(var, bound * bound / 3.0f, 0.1f * bound * bound / 3.0f);
}

TEST(NnActivation, EveryActivationsGradient) {
  for (Activation kind : {Activation::kMish, Activation::kReLU, Activation::kELU, Activation::kGELU,
                          Activation::kTanh, Activation::kSoftplus}) {
    PhiloxStream rng(3);
    nn::Act<double> act(kind);
    MatD x = random_mat(6, 5, rng, 2.0), R = random_mat(6, 5, rng);
    x(0, 0) = 25.0;  // Softplus's linear branch above PyTorch's threshold 20
    // Keep ReLU and ELU inputs away from their kink so central differences are valid.
    if (kind == Activation::kReLU || kind == Activation::kELU)
      x = x.unaryExpr([](double v) { return std::abs(v) < 0.01 ? 0.5 : v; });
    auto fwd = [&] { return MatD(act.forward(x)); };
    fwd();
    const MatD dx = act.backward(R);
    SCOPED_TRACE(static_cast<int>(kind));
    check_input_grad(x, fwd, dx, R);
  }
}

// The fused functors of trainer/nn/mish_ops.h against the lazy expression trees Act<T>
// used before them: the same bits in float, for shapes whose element count is not a
// multiple of the SIMD width (Eigen evaluates the tail outside whole packets), and inputs
// across Mish's range, past the exp cap at 20 and in its saturated negative tail.
TEST(NnActivation, FusedMishMatchesTheExpressionFormBitForBit) {
  PhiloxStream rng(11);
  for (auto [rows, cols] : {std::pair{256, 63}, std::pair{7, 5}, std::pair{1, 1}, std::pair{512, 16}}) {
    Mat<float> x(rows, cols), dy(rows, cols);
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      x.data()[i] = static_cast<float>((rng.uniform() - 0.5) * 60.0);  // [-30, 30]
      dy.data()[i] = static_cast<float>(rng.uniform() - 0.5);
    }
    const auto e = x.array().min(20.0f).exp();
    const auto n = e * (e + 2.0f);
    const Mat<float> y_expr = (x.array() * n / (n + 2.0f)).matrix();
    const auto tsp = n / (n + 2.0f);
    const auto sig = e / (e + 1.0f);
    const Mat<float> dx_expr = (dy.array() * (tsp + x.array() * (1.0f - tsp * tsp) * sig)).matrix();

    nn::Act<float> act(Activation::kMish);
    const Mat<float> y = act.forward(x);
    const Mat<float> dx = act.backward(dy);
    ASSERT_EQ(y.size(), y_expr.size());
    for (Eigen::Index i = 0; i < y.size(); ++i) {
      ASSERT_EQ(std::memcmp(&y.data()[i], &y_expr.data()[i], sizeof(float)), 0)
          << rows << "x" << cols << " element " << i << ": x " << x.data()[i] << " y " << y.data()[i]
          << " expression " << y_expr.data()[i];
      ASSERT_EQ(std::memcmp(&dx.data()[i], &dx_expr.data()[i], sizeof(float)), 0)
          << rows << "x" << cols << " element " << i << ": x " << x.data()[i] << " dx " << dx.data()[i]
          << " expression " << dx_expr.data()[i];
    }
  }
}

TEST(NnActivation, MishValues) {
  // mish(x) = x tanh(ln(1 + e^x)); reference values computed by hand.
  EXPECT_NEAR(nn::mish(0.0), 0.0, 1e-15);
  EXPECT_NEAR(nn::mish(1.0), 1.0 * std::tanh(std::log1p(std::exp(1.0))), 1e-15);
  EXPECT_NEAR(nn::mish(1.0), 0.8650983882673103, 1e-12);
  EXPECT_NEAR(nn::mish(-1.0), -0.3034014613741456, 1e-12);
  EXPECT_NEAR(nn::mish(30.0), 30.0, 1e-12);
}

TEST(NnTime, SinusoidalEmbeddingFormula) {
  const Mat<double> e = nn::sinusoidal_embedding<double>({0, 3, 19}, 16);
  ASSERT_EQ(e.rows(), 16);
  const int half = 8;
  for (int c = 0; c < 3; ++c) {
    const double t = c == 0 ? 0 : (c == 1 ? 3 : 19);
    for (int i = 0; i < half; ++i) {
      const double f = std::exp(-i * std::log(10000.0) / (half - 1));
      EXPECT_NEAR(e(i, c), std::sin(t * f), 1e-15);
      EXPECT_NEAR(e(half + i, c), std::cos(t * f), 1e-15);
    }
  }
  EXPECT_THROW(nn::sinusoidal_embedding<double>({1}, 5), std::invalid_argument);
}

TEST(NnTime, TimeMlpGradients) {
  PhiloxStream rng(4);
  nn::TimeMlp<double> tm(8);
  tm.init_pytorch(rng);
  const std::vector<int> t{0, 5, 11, 19};
  const MatD R = random_mat(8, 4, rng);
  nn::ParamList<double> p;
  tm.params(p, "time");
  check_param_grads(p, [&] { return MatD(tm.forward(t)); }, [&](const MatD& r) { tm.backward(r); }, R);
}

TEST(NnResidual, BlockGradients) {
  for (Activation kind : {Activation::kMish, Activation::kReLU}) {
    PhiloxStream rng(5);
    nn::ResidualBlock<double> blk(6, kind);
    blk.init_pytorch(rng);
    MatD x = random_mat(6, 3, rng), R = random_mat(6, 3, rng);
    nn::ParamList<double> p;
    blk.params(p, "blk");
    auto fwd = [&] { return MatD(blk.forward(x)); };
    check_param_grads(p, fwd, [&](const MatD& r) { blk.backward(r); }, R);
    fwd();
    const MatD dx = blk.backward(R);
    check_input_grad(x, fwd, dx, R);
  }
}

TEST(NnResidual, ForwardIsPreActivation) {
  // y = x + L2(act(L1(act(x)))), by hand.
  PhiloxStream rng(6);
  nn::ResidualBlock<double> blk(4, Activation::kReLU);
  blk.init_pytorch(rng);
  const MatD x = random_mat(4, 2, rng);
  const MatD relu_x = x.cwiseMax(0.0);
  MatD h = blk.l1.W * relu_x;
  h.colwise() += blk.l1.b;
  MatD y = blk.l2.W * h.cwiseMax(0.0);
  y.colwise() += blk.l2.b;
  y += x;
  EXPECT_LT((MatD(blk.forward(x)) - y).cwiseAbs().maxCoeff(), 1e-14);
}

struct MlpCase {
  bool residual;
  Activation act;
};

TEST(NnMlp, ResidualAndPlainGradients) {
  for (MlpCase c : {MlpCase{true, Activation::kMish}, MlpCase{true, Activation::kReLU},
                    MlpCase{false, Activation::kMish}, MlpCase{false, Activation::kReLU}}) {
    PhiloxStream rng(8);
    nn::Mlp<double> m(5, c.residual ? std::vector<int>{7, 7, 7, 7, 7} : std::vector<int>{7, 6, 5}, 3, c.act,
                      c.residual);
    m.init_pytorch(rng);
    MatD x = random_mat(5, 4, rng), R = random_mat(3, 4, rng);
    auto fwd = [&] { return MatD(m.forward(x)); };
    check_param_grads(m.params(), fwd, [&](const MatD& r) { m.backward(r); }, R);
    fwd();
    const MatD dx = m.backward(R);
    check_input_grad(x, fwd, dx, R);
  }
}

TEST(NnMlp, LayerCountsFollowDppo) {
  // [512]^3 residual: Linear(in,h), one block (2 linears), Linear(h,out) = 4 layers (SPEC 2).
  nn::Mlp<float> r(10, {32, 32, 32}, 2, Activation::kMish, true);
  EXPECT_EQ(r.to_weights().layers.size(), 4u);
  nn::Mlp<float> p(10, {32, 16}, 2, Activation::kMish, false);
  EXPECT_EQ(p.to_weights().layers.size(), 3u);
  EXPECT_THROW(nn::Mlp<float>(10, {32, 32}, 2, Activation::kMish, true), std::invalid_argument);
  EXPECT_THROW(nn::Mlp<float>(10, {32, 16, 32}, 2, Activation::kMish, true), std::invalid_argument);
}

Dimensions small_dims() {
  Dimensions d;
  d.obs_dim = 3;
  d.action_dim = 2;
  d.horizon_steps = 2;
  d.act_steps = 2;
  d.cond_steps = 2;
  return d;
}

void check_diffusion_net(nn::DiffusionMlp<double>& net, int seed) {
  PhiloxStream rng(seed);
  net.init_pytorch(rng);
  const int B = 3;
  MatD x = random_mat(net.x_dim(), B, rng), obs = random_mat(net.obs_dim(), B, rng);
  const std::vector<int> t{0, 7, 19};
  const MatD R = random_mat(net.out_dim(), B, rng);
  auto fwd = [&] { return MatD(net.forward(x, t, obs)); };
  check_param_grads(net.params(), fwd, [&](const MatD& r) { net.backward(r); }, R);
  fwd();
  MatD dx, dobs;
  net.backward(R, &dx, &dobs);
  check_input_grad(x, fwd, dx, R);
  check_input_grad(obs, fwd, dobs, R);
}

TEST(NnNetworks, ActorGradients) {
  nn::NetworkConfig c{{8, 8, 8}, 8, Activation::kMish, true};
  auto actor = nn::make_actor<double>(small_dims(), c);
  EXPECT_EQ(actor.out_dim(), 4);
  check_diffusion_net(actor, 10);
  nn::NetworkConfig plain{{8, 6}, 4, Activation::kReLU, false};
  auto actor2 = nn::make_actor<double>(small_dims(), plain);
  check_diffusion_net(actor2, 11);
}

TEST(NnNetworks, InnerValueGradients) {
  nn::NetworkConfig c{{8, 8, 8}, 32, Activation::kMish, false};
  auto vk = nn::make_inner_value<double>(small_dims(), c);
  EXPECT_EQ(vk.out_dim(), 1);
  EXPECT_EQ(vk.time_dim(), 32);
  check_diffusion_net(vk, 12);
}

TEST(NnNetworks, ValueAndQGradients) {
  nn::NetworkConfig c{{8, 8, 8}, 16, Activation::kMish, false};
  for (int which = 0; which < 2; ++which) {
    auto m = which == 0 ? nn::make_value<double>(small_dims(), c) : nn::make_q_head<double>(small_dims(), c);
    EXPECT_EQ(m.in_dim(), which == 0 ? 6 : 10);
    EXPECT_EQ(m.out_dim(), 1);
    PhiloxStream rng(13 + which);
    m.init_pytorch(rng);
    check_network_grads(m, rng);
  }
}

TEST(NnNetworks, InputOrderOfActorAndInnerValue) {
  // The actor's first layer sees [x, temb, obs]; V_k's sees [obs, x, temb]. Perturbing only
  // obs must change the pre-activation through the columns at the documented offsets.
  nn::NetworkConfig c{{4}, 4, Activation::kMish, false};
  Dimensions d = small_dims();
  d.cond_steps = 1;
  auto actor = nn::make_actor<double>(d, c);
  auto vk = nn::make_inner_value<double>(d, c);
  PhiloxStream rng(14);
  actor.init_pytorch(rng);
  vk.init_pytorch(rng);
  const MatD x = random_mat(4, 1, rng), obs = random_mat(3, 1, rng);
  for (auto* net : {&actor, &vk}) {
    auto& first = *net->mlp().linears()[0];
    const int obs_offset = net == &actor ? 4 + 4 : 0;
    first.W.setZero();
    first.W.middleCols(obs_offset, 3).setOnes();  // only obs columns connected
    const double y0 = net->forward(x, {3}, obs)(0, 0);
    MatD obs2 = obs;
    obs2(0, 0) += 1.0;
    const double y1 = net->forward(x, {3}, obs2)(0, 0);
    MatD x2 = x;
    x2(0, 0) += 1.0;
    const double y2 = net->forward(x2, {3}, obs)(0, 0);
    EXPECT_NE(y0, y1);
    EXPECT_EQ(y0, y2);  // x is disconnected
  }
}

TEST(NnNetworks, WeightsRoundTrip) {
  nn::NetworkConfig c{{8, 8, 8}, 8, Activation::kReLU, true};
  auto actor = nn::make_actor<float>(small_dims(), c);
  PhiloxStream rng(15);
  actor.init_pytorch(rng);
  const DiffusionMlpWeights w = actor.to_weights();
  EXPECT_EQ(w.mlp.layers.size(), 4u);
  EXPECT_EQ(w.mlp.layers[0].in, 4 + 8 + 6);
  EXPECT_EQ(w.mlp.activation, Activation::kReLU);
  auto back = nn::DiffusionMlp<float>::from_weights(w, 4, 6);
  PhiloxStream r2(16);
  Mat<float> x = random_mat(4, 3, r2).cast<float>(), obs = random_mat(6, 3, r2).cast<float>();
  EXPECT_EQ(Mat<float>(actor.forward(x, {1, 2, 3}, obs)), Mat<float>(back.forward(x, {1, 2, 3}, obs)));
  // Row-major layout of LinearWeights: weight[o * in + i] = W(o, i).
  EXPECT_EQ(w.mlp.layers[1].weight[1 * 8 + 2], actor.mlp().linears()[1]->W(1, 2));
  EXPECT_THROW(nn::DiffusionMlp<float>::from_weights(w, 4, 5), std::invalid_argument);
  const MlpWeights vw = nn::make_value<float>(small_dims(), c).to_weights();
  EXPECT_EQ(nn::Mlp<float>::from_weights(vw).to_weights().layers.size(), vw.layers.size());
}

// Networks with DPPO's optional features (the authors' DIA critics, imported DPPO actors):
// LayerNorm in plain and residual MLPs, every activation, the observation encoder.
TEST(NnNetworks, LayerNormAndEncoderNetworksGradients) {
  for (bool residual : {false, true}) {
    nn::NetworkConfig q{residual ? std::vector<int>{8, 8, 8} : std::vector<int>{8, 7, 6}, 16, Activation::kTanh,
                        residual, true};
    auto m = nn::make_q_head<double>(small_dims(), q);
    EXPECT_EQ(m.to_weights().layer_norms.size(), residual ? 2u : 3u);
    PhiloxStream rng(40 + residual);
    m.init_pytorch(rng);
    for (auto* n : m.norms()) {  // away from PyTorch's (1, 0) start, so the affine part is checked
      n->weight = Vec<double>::Random(n->width()).array() * 0.5 + 1.0;
      n->bias = Vec<double>::Random(n->width()) * 0.3;
    }
    check_network_grads(m, rng);
  }
  nn::NetworkConfig vk{{8, 8, 8}, 32, Activation::kMish, true, true};
  auto inner = nn::make_inner_value<double>(small_dims(), vk);
  EXPECT_TRUE(inner.mlp().use_layernorm());
  check_diffusion_net(inner, 42);
  nn::NetworkConfig enc{{8, 8, 8}, 8, Activation::kMish, true, false, {5, 3}};
  auto actor = nn::make_actor<double>(small_dims(), enc);
  EXPECT_TRUE(actor.has_cond_mlp());
  EXPECT_EQ(actor.mlp().in_dim(), 4 + 8 + 3);  // x, temb, encoded obs (width 3)
  check_diffusion_net(actor, 43);
}

TEST(NnNetworks, LayerNormNormalisesEachColumn) {
  nn::LayerNorm<double> ln(4, 1e-5);
  MatD x(4, 2);
  x << 1, 10, 2, 10, 3, 10, 4, 10;
  const MatD y = ln.forward(x);
  EXPECT_NEAR(y.col(0).mean(), 0.0, 1e-12);
  EXPECT_NEAR(std::sqrt(y.col(0).array().square().mean()), std::sqrt(1.25 / (1.25 + 1e-5)), 1e-9);
  EXPECT_NEAR(y.col(1).cwiseAbs().maxCoeff(), 0.0, 1e-12);  // a constant column maps to the bias
  ln.bias.setConstant(0.5);
  EXPECT_NEAR(MatD(ln.forward(x)).col(1).minCoeff(), 0.5, 1e-12);
}

TEST(NnNetworks, EncoderAndLayerNormRoundTrip) {
  nn::NetworkConfig c{{8, 8, 8}, 8, Activation::kGELU, true, true, {6, 4}};
  auto actor = nn::make_actor<float>(small_dims(), c);
  PhiloxStream rng(44);
  actor.init_pytorch(rng);
  actor.mlp().norms()[1]->bias.setConstant(0.25f);
  const DiffusionMlpWeights w = actor.to_weights();
  ASSERT_TRUE(w.cond_mlp.has_value());
  EXPECT_EQ(w.cond_mlp->layers.size(), 2u);
  ASSERT_EQ(w.mlp.layer_norms.size(), 2u);
  EXPECT_FLOAT_EQ(w.mlp.layer_norms[0].eps, 1e-6f);  // the residual block's eps
  EXPECT_EQ(w.mlp.layer_norms[1].bias[3], 0.25f);
  auto back = nn::DiffusionMlp<float>::from_weights(w, 4, 6);
  Mat<float> x = random_mat(4, 3, rng).cast<float>(), obs = random_mat(6, 3, rng).cast<float>();
  EXPECT_EQ(Mat<float>(actor.forward(x, {1, 2, 3}, obs)), Mat<float>(back.forward(x, {1, 2, 3}, obs)));
  DiffusionMlpWeights bad = w;
  bad.mlp.layer_norms.pop_back();
  EXPECT_THROW(nn::DiffusionMlp<float>::from_weights(bad, 4, 6), std::invalid_argument);
  bad = w;
  bad.mlp.layer_norms[0].weight.resize(7);
  EXPECT_THROW(nn::DiffusionMlp<float>::from_weights(bad, 4, 6), std::invalid_argument);
  EXPECT_THROW(nn::DiffusionMlp<float>::from_weights(w, 4, 5), std::invalid_argument);  // encoder input 6
  const MlpWeights plain = nn::make_q_head<float>(small_dims(), {{8, 8}, 16, Activation::kTanh, false, true}).to_weights();
  EXPECT_FLOAT_EQ(plain.layer_norms[0].eps, 1e-5f);  // nn.LayerNorm's default in DPPO's plain MLP
}

TEST(NnDdpmMean, MatchesFormulaAndGradients) {
  DdpmConstants q;
  fill_cosine_schedule(20, q);
  const StepCoefficients c = step_coefficients(q);
  PhiloxStream rng(17);
  const int B = 6;
  MatD x = random_mat(4, B, rng), eps = random_mat(4, B, rng);
  const std::vector<int> t{0, 1, 5, 10, 15, 19};
  nn::DdpmMeanCache<double> cache;
  const MatD mu = nn::ddpm_mean(c, x, eps, t, 1.0, &cache);
  int clipped = 0;
  for (int j = 0; j < B; ++j)
    for (int i = 0; i < 4; ++i) {
      const double x0r = double(c.x0_from_xt[t[j]]) * x(i, j) - double(c.x0_from_eps[t[j]]) * eps(i, j);
      const double x0 = std::clamp(x0r, -1.0, 1.0);
      clipped += x0 != x0r;
      EXPECT_NEAR(mu(i, j), double(c.mu_from_x0[t[j]]) * x0 + double(c.mu_from_xt[t[j]]) * x(i, j), 1e-14);
    }
  EXPECT_GT(clipped, 0);  // the check below covers both regimes
  EXPECT_LT(clipped, 4 * B);
  const MatD R = random_mat(4, B, rng);
  MatD dx;
  const MatD deps = nn::ddpm_mean_backward(c, cache, R, &dx);
  auto f_eps = [&] { return nn::ddpm_mean(c, x, eps, t, 1.0); };
  check_input_grad(eps, f_eps, deps, R);
  check_input_grad(x, f_eps, dx, R);
}

}  // namespace
}  // namespace dia::test
