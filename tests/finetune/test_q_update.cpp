// The Q-ensemble regression (trainer/finetune/q_update.h) on a chain whose true Q is known:
// every decision earns 1, nothing ends, V(s_T) = 0, so Q(s_t, .) = (1 - gamma^(T-t)) / (1 - gamma).
// The iteration schedule must fit its one Bellman backup (y = r + gamma Qbar_target_init) and
// copy the target; the per-step schedule must get far closer to the true Q with the same
// gradient steps, because every step backs up once more.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numeric>

#include "trainer/finetune/critics.h"
#include "trainer/finetune/finetune.h"
#include "trainer/finetune/q_update.h"

using namespace dia;
using namespace dia::finetune;

namespace {

constexpr int kT = 10, kN = 16, kO = 4, kDa = 2, kTa = 2;
constexpr double kGamma = 0.8;

struct Chain {
  std::vector<float> obs, actions, rewards, last_values;
  std::vector<uint8_t> dones;
  TdData td() const {
    TdData d;
    d.n_steps = kT;
    d.n_envs = kN;
    d.obs = obs.data();
    d.actions = actions.data();
    d.rewards = rewards.data();
    d.dones = dones.data();
    d.last_values = last_values.data();
    d.gamma = kGamma;
    return d;
  }
  double true_q(int b) const { return (1 - std::pow(kGamma, kT - b / kN)) / (1 - kGamma); }
};

Chain make_chain() {
  Chain c;
  PhiloxStream rng(3, 0);
  const int B = kT * kN;
  c.obs.resize(static_cast<size_t>(B) * kO);
  c.actions.resize(static_cast<size_t>(B) * kTa * kDa);
  for (int b = 0; b < B; ++b) {
    c.obs[static_cast<size_t>(b) * kO] = static_cast<float>(b / kN) / kT;  // time is observed
    for (int i = 1; i < kO; ++i) c.obs[static_cast<size_t>(b) * kO + i] = 0.3f * rng.normal();
  }
  for (auto& a : c.actions) a = 0.5f * rng.normal();  // Q does not depend on the action
  c.rewards.assign(B, 1.f);
  c.dones.assign(B, 0);
  c.last_values.assign(kN, 0.f);
  return c;
}

std::unique_ptr<Critics> make_critics() {
  FinetuneConfig cfg;
  cfg.method = Method::kDia;
  cfg.q_heads = 2;
  cfg.q_lr = 1e-3;
  cfg.q_network.mlp_dims = {64, 64, 64};
  cfg.critic.mlp_dims = {16};
  cfg.vk_network.mlp_dims = {16};
  cfg.vk_network.time_dim = 8;
  Dimensions d;
  d.obs_dim = kO;
  d.action_dim = kDa;
  d.horizon_steps = kTa;
  d.act_steps = kTa;
  return Critics::create(cfg, d, 11, nullptr);
}

double rms_error(Critics& cr, const Chain& c, const std::vector<float>& want) {
  const int B = kT * kN;
  const auto q = cr.q_of(c.obs.data(), c.actions.data(), B, false);
  double s = 0;
  for (int b = 0; b < B; ++b) s += (q[b] - want[b]) * (q[b] - want[b]);
  return std::sqrt(s / B);
}

double update(Critics& cr, const Chain& c, QTargetUpdate mode, int epochs) {
  QUpdateOptions o;
  o.epochs = epochs;
  o.minibatch = 40;
  o.target_update = mode;
  o.tau = 1.0;
  std::vector<int> inds(kT * kN);
  std::iota(inds.begin(), inds.end(), 0);
  PhiloxStream rng(4, 0);
  return update_q_ensemble(cr, c.td(), o, inds, rng, 0);
}

}  // namespace

TEST(QUpdate, IterationScheduleFitsOneBackupAndCopiesTheTarget) {
  const Chain c = make_chain();
  auto cr = make_critics();
  const int B = kT * kN;
  // The one backup it should fit: y = 1 + gamma Qbar_target_init(next), 0 after the last step.
  const auto q0 = cr->q_of(c.obs.data(), c.actions.data(), B, true);
  std::vector<float> y(B), truth(B);
  for (int b = 0; b < B; ++b) {
    y[b] = static_cast<float>(1 + (b / kN == kT - 1 ? 0.0 : kGamma * q0[b + kN]));
    truth[b] = static_cast<float>(c.true_q(b));
  }
  const double before = rms_error(*cr, c, y);
  const double loss = update(*cr, c, QTargetUpdate::kIteration, 100);
  EXPECT_TRUE(std::isfinite(loss));
  EXPECT_LT(rms_error(*cr, c, y), 0.25 * before);
  // tau = 1: the target heads are now the online heads, bit for bit.
  const auto q_on = cr->q_of(c.obs.data(), c.actions.data(), B, false);
  const auto q_tg = cr->q_of(c.obs.data(), c.actions.data(), B, true);
  EXPECT_EQ(q_on, q_tg);
  // One backup is far from the 10-step truth.
  EXPECT_GT(rms_error(*cr, c, truth), 1.0);
}

TEST(QUpdate, StepScheduleBacksUpEveryGradientStep) {
  const Chain c = make_chain();
  std::vector<float> truth(kT * kN);
  for (int b = 0; b < kT * kN; ++b) truth[b] = static_cast<float>(c.true_q(b));
  auto it = make_critics();
  auto st = make_critics();
  update(*it, c, QTargetUpdate::kIteration, 100);
  update(*st, c, QTargetUpdate::kStep, 100);
  const double e_it = rms_error(*it, c, truth), e_st = rms_error(*st, c, truth);
  std::printf("RMS error to the true Q after 400 gradient steps: iteration %.3f, step %.3f\n", e_it, e_st);
  EXPECT_LT(e_st, 0.3 * e_it) << "iteration " << e_it << ", step " << e_st;
  EXPECT_LT(e_st, 0.5);  // the truth spans 1 .. 4.46
}

TEST(QUpdate, NonFiniteRewardThrows) {
  Chain c = make_chain();
  c.rewards[7] = std::nanf("");
  auto cr = make_critics();
  EXPECT_THROW(update(*cr, c, QTargetUpdate::kStep, 1), NonFiniteError);
}
