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

// A chain MDP whose Q is known: every decision earns 1, nothing ends, V(s_T) = 0, so
// Q(s_t, .) = (1 - gamma^(T-t)) / (1 - gamma). The time t is observed (column 0, as
// time_scale * t / T + time_offset); the other columns and the actions are noise.
struct ChainMdp {
  int T, N, O, Da, Ta;
  double gamma;
  std::vector<float> obs, actions, rewards, last_values, returns;  // returns = the true Q
  std::vector<uint8_t> dones;
  ChainMdp(int T_, int N_, int Ta_, double gamma_, uint64_t seed, float time_scale, float time_offset)
      : T(T_), N(N_), O(4), Da(2), Ta(Ta_), gamma(gamma_) {
    PhiloxStream rng(seed, 0);
    const int B = T * N;
    obs.resize(static_cast<size_t>(B) * O);
    actions.resize(static_cast<size_t>(B) * Ta * Da);
    for (int b = 0; b < B; ++b) {
      obs[static_cast<size_t>(b) * O] = time_scale * static_cast<float>(b / N) / T + time_offset;
      for (int i = 1; i < O; ++i) obs[static_cast<size_t>(b) * O + i] = 0.3f * rng.normal();
    }
    for (auto& a : actions) a = 0.5f * rng.normal();  // Q does not depend on the action
    rewards.assign(B, 1.f);
    dones.assign(B, 0);
    last_values.assign(N, 0.f);
    for (int b = 0; b < B; ++b) returns.push_back(static_cast<float>(true_q(b)));
  }
  double true_q(int b) const { return (1 - std::pow(gamma, T - b / N)) / (1 - gamma); }
  TdData td() const {
    TdData d;
    d.n_steps = T;
    d.n_envs = N;
    d.obs = obs.data();
    d.actions = actions.data();
    d.rewards = rewards.data();
    d.dones = dones.data();
    d.last_values = last_values.data();
    d.returns = returns.data();
    d.gamma = gamma;
    return d;
  }
};

ChainMdp make_chain() { return ChainMdp(kT, kN, kTa, kGamma, 3, 1.f, 0.f); }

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

double rms_error(Critics& cr, const ChainMdp& c, const std::vector<float>& want) {
  const int B = kT * kN;
  const auto q = cr.q_of(c.obs.data(), c.actions.data(), B, false);
  double s = 0;
  for (int b = 0; b < B; ++b) s += (q[b] - want[b]) * (q[b] - want[b]);
  return std::sqrt(s / B);
}

double update(Critics& cr, const ChainMdp& c, QTargetUpdate mode, int epochs) {
  QUpdateOptions o;
  o.epochs = epochs;
  o.minibatch = 40;
  o.target_update = mode;
  o.tau = 1.0;
  PhiloxStream rng(4, 0);
  return update_q_ensemble(cr, {c.td()}, o, rng, 0);
}

}  // namespace

TEST(QUpdate, IterationScheduleFitsOneBackupAndCopiesTheTarget) {
  const ChainMdp c = make_chain();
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
  const ChainMdp c = make_chain();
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

// An Avoid-sized iteration (25 decisions x 50 envs, Ta 4, gamma 0.99, time scaled to
// [-1, 1)): the true Q spans 1 .. 22.2.
ChainMdp avoid_sized_chain() { return ChainMdp(25, 50, 4, 0.99, 5, 2.f, -1.f); }

// The critics and Q options exactly as a DIA config without dia.q_* keys builds them.
std::unique_ptr<Critics> default_critics(FinetuneConfig& cfg) {
  cfg.method = Method::kDia;
  Dimensions d;
  const ChainMdp shape = avoid_sized_chain();
  d.obs_dim = shape.O;
  d.action_dim = shape.Da;
  d.horizon_steps = shape.Ta;
  d.act_steps = shape.Ta;
  return Critics::create(cfg, d, 11, nullptr);
}
QUpdateOptions default_q_options(const FinetuneConfig& cfg) {
  QUpdateOptions o;
  o.epochs = cfg.q_update_epochs;
  o.minibatch = cfg.q_batch_size;
  o.target = cfg.q_target;
  o.target_update = cfg.q_target_update;
  o.tau = cfg.q_tau;
  return o;
}

double rms_to_truth(Critics& cr, const ChainMdp& c, double* sd_truth) {
  const int B = c.T * c.N;
  const auto q = cr.q_of(c.obs.data(), c.actions.data(), B, false);
  double s = 0, m = 0, v = 0;
  for (int b = 0; b < B; ++b) m += c.true_q(b) / B;
  for (int b = 0; b < B; ++b) {
    s += (q[b] - c.true_q(b)) * (q[b] - c.true_q(b));
    v += (c.true_q(b) - m) * (c.true_q(b) - m);
  }
  *sd_truth = std::sqrt(v / B);
  return std::sqrt(s / B);
}

TEST(QUpdate, DefaultsTrackTheTrueQWithinOneIteration) {
  // SPEC 6.1 (revised): one iteration's Q updates with the default schedule bring Qhat
  // within 10% of sd(Q) of the true Q. The first schedule (targets copied once per
  // iteration, the PPO minibatch reused) fitted one Bellman backup and fails this.
  const ChainMdp c = avoid_sized_chain();
  FinetuneConfig cfg;
  auto cr = default_critics(cfg);
  PhiloxStream rng(4, 0);
  const double loss = update_q_ensemble(*cr, {c.td()}, default_q_options(cfg), rng, 0);
  EXPECT_TRUE(std::isfinite(loss));
  double sd = 0;
  const double err = rms_to_truth(*cr, c, &sd);
  std::printf("defaults: RMS error %.3f, sd(Q) %.3f (%.1f%%)\n", err, sd, 100 * err / sd);
  EXPECT_LT(err, 0.1 * sd);

  // td0 with the same amount of fitting (the sweep's runner-up) bootstraps its way there too.
  FinetuneConfig td_cfg;
  td_cfg.q_target = QTarget::kTd0;
  auto td_cr = default_critics(td_cfg);
  PhiloxStream rng_td(4, 0);
  update_q_ensemble(*td_cr, {c.td()}, default_q_options(td_cfg), rng_td, 0);
  const double td_err = rms_to_truth(*td_cr, c, &sd);
  std::printf("td0: RMS error %.3f (%.1f%% of sd)\n", td_err, 100 * td_err / sd);
  EXPECT_LT(td_err, 0.1 * sd);

  FinetuneConfig old_cfg;  // the first SPEC 6.1: td0, iteration schedule, PPO minibatch (625), 10 epochs
  old_cfg.q_target = QTarget::kTd0;
  old_cfg.q_target_update = QTargetUpdate::kIteration;
  old_cfg.q_batch_size = 625;
  old_cfg.q_update_epochs = 10;
  auto old_cr = default_critics(old_cfg);
  PhiloxStream rng2(4, 0);
  update_q_ensemble(*old_cr, {c.td()}, default_q_options(old_cfg), rng2, 0);
  const double old_err = rms_to_truth(*old_cr, c, &sd);
  std::printf("first SPEC 6.1 schedule: RMS error %.3f (%.1f%% of sd)\n", old_err, 100 * old_err / sd);
  EXPECT_GT(old_err, 0.3 * sd);
}

TEST(QUpdate, GaeReturnRegressesTheGivenReturnsAndReplayAddsBlocks) {
  // gae_return: targets are the block's R_t, whatever the target heads say. Two blocks (a
  // replayed iteration and this one) are both fitted: the second block's returns are the
  // first's plus 5, told apart by an observation column.
  ChainMdp a = avoid_sized_chain(), b = avoid_sized_chain();
  for (size_t i = 0; i < b.returns.size(); ++i) b.returns[i] += 5.f;
  for (size_t r = 0; r < b.obs.size() / b.O; ++r) {
    a.obs[r * a.O + 1] = -1.f;
    b.obs[r * b.O + 1] = 1.f;
  }
  FinetuneConfig cfg;
  cfg.q_target = QTarget::kGaeReturn;
  auto cr = default_critics(cfg);
  PhiloxStream rng(4, 0);
  update_q_ensemble(*cr, {a.td(), b.td()}, default_q_options(cfg), rng, 0);
  const int B = a.T * a.N;
  const auto qa = cr->q_of(a.obs.data(), a.actions.data(), B, false);
  const auto qb = cr->q_of(b.obs.data(), b.actions.data(), B, false);
  double ea = 0, eb = 0;
  for (int i = 0; i < B; ++i) {
    ea += (qa[i] - a.returns[i]) * (qa[i] - a.returns[i]) / B;
    eb += (qb[i] - b.returns[i]) * (qb[i] - b.returns[i]) / B;
  }
  EXPECT_LT(std::sqrt(ea), 1.0);
  EXPECT_LT(std::sqrt(eb), 1.0);
  // A block without returns is refused under gae_return.
  TdData no_ret = a.td();
  no_ret.returns = nullptr;
  EXPECT_THROW(update_q_ensemble(*cr, {no_ret}, default_q_options(cfg), rng, 0), std::invalid_argument);
}

TEST(QUpdate, HealthFigures) {
  // corr and sd ratio worked by hand: q = 2 r + 1 -> corr 1, ratio 2; q = -r -> corr -1.
  const std::vector<float> r = {1, 2, 3, 4};
  const auto h = q_health({3, 5, 7, 9}, r);
  EXPECT_NEAR(h.return_corr, 1.0, 1e-12);
  EXPECT_NEAR(h.sd_ratio, 2.0, 1e-12);
  const auto g = q_health({-1, -2, -3, -4}, r);
  EXPECT_NEAR(g.return_corr, -1.0, 1e-12);
  EXPECT_NEAR(g.sd_ratio, 1.0, 1e-12);
  EXPECT_TRUE(std::isnan(q_health({1, 1, 1, 1}, r).return_corr));  // no spread in Qhat
}

TEST(QUpdate, NonFiniteRewardThrows) {
  ChainMdp c = make_chain();
  c.rewards[7] = std::nanf("");
  auto cr = make_critics();
  EXPECT_THROW(update(*cr, c, QTargetUpdate::kStep, 1), NonFiniteError);
}
