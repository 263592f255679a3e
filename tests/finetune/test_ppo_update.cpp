// The whole actor side of a PPO step (actor -> DDPM mean -> SPEC 4 log-prob -> clipped
// loss) against finite differences of the loss, on a tiny random actor: the directional
// derivative along random parameter directions must match the analytic gradient.
#include <gtest/gtest.h>

#include <cmath>

#include "runtime/ddpm.h"
#include "runtime/rng.h"
#include "step_batch_util.h"
#include "trainer/finetune/ppo_update.h"

using namespace dia;
using namespace dia::finetune;

TEST(PpoUpdate, PolicyLossGradientMatchesFiniteDifferences) {
  const int Ta = 4, Da = 2, A = Ta * Da, O = 4, K = 5, M = 12;
  Dimensions d;
  d.obs_dim = O;
  d.action_dim = Da;
  d.horizon_steps = Ta;
  d.act_steps = 3;  // the last row is not executed: no gradient from it
  d.cond_steps = 1;
  nn::NetworkConfig nc;
  nc.mlp_dims = {16, 16, 16};
  nc.time_dim = 8;
  nc.activation_type = Activation::kMish;
  auto actor = nn::make_actor<float>(d, nc);
  PhiloxStream rng(21, 0);
  actor.init_pytorch(rng);
  DdpmConstants ddpm;
  ddpm.denoising_steps = 10;
  ddpm.ft_denoising_steps = K;
  fill_cosine_schedule(10, ddpm);
  const StepCoefficients coef = step_coefficients(ddpm);
  LogprobSpec spec;
  spec.coef = &coef;
  spec.denoised_clip_value = 1.0f;
  spec.min_logprob_denoising_std = 0.1f;
  spec.horizon_steps = Ta;
  spec.action_dim = Da;
  spec.act_steps = 3;

  const StepBatch b = fttest::random_step_batch(A, O, K, M, rng);
  std::vector<float> adv(M * K), old(M * K);
  for (auto& a : adv) a = rng.normal();
  // old log-probs a little off the current ones so that some ratios are clipped.
  const auto cur = actor_logprobs(actor, spec, b);
  for (int c = 0; c < M * K; ++c) old[c] = cur[c] + 0.05f * rng.normal();
  const std::vector<float> clip(K, 0.04f);

  const auto st = actor_policy_loss(actor, spec, b, adv, old, clip, K, true);
  EXPECT_GT(st.clipfrac, 0.0);  // both branches of the clipped loss are exercised
  EXPECT_LT(st.clipfrac, 1.0);
  auto params = actor.params();
  std::vector<std::vector<float>> grad;
  for (auto& p : params) grad.emplace_back(p.grad, p.grad + p.size);
  for (int trial = 0; trial < 3; ++trial) {
    std::vector<std::vector<float>> dir;
    double analytic = 0, norm = 0;
    for (size_t i = 0; i < params.size(); ++i) {
      dir.emplace_back(params[i].size);
      for (auto& x : dir.back()) {
        x = rng.normal();
        norm += x * x;
      }
    }
    norm = std::sqrt(norm);
    for (size_t i = 0; i < params.size(); ++i)
      for (Eigen::Index j = 0; j < params[i].size; ++j) {
        dir[i][j] /= static_cast<float>(norm);
        analytic += static_cast<double>(dir[i][j]) * grad[i][j];
      }
    const float h = 2e-3f;
    auto shifted = [&](float s) {
      for (size_t i = 0; i < params.size(); ++i)
        for (Eigen::Index j = 0; j < params[i].size; ++j) params[i].value[j] += s * dir[i][j];
      const double l = actor_policy_loss(actor, spec, b, adv, old, clip, K, false).loss;
      for (size_t i = 0; i < params.size(); ++i)
        for (Eigen::Index j = 0; j < params[i].size; ++j) params[i].value[j] -= s * dir[i][j];
      return l;
    };
    const double fd = (shifted(h) - shifted(-h)) / (2 * h);
    EXPECT_NEAR(fd, analytic, 0.05 * std::abs(analytic) + 2e-5) << "trial " << trial;
    EXPECT_GT(std::abs(analytic), 1e-5);
  }
}
