// Parity of the runtime's kernels and sampler with an independent plain double-precision
// reference written here (loops only, no Eigen, no runtime kernels): eps prediction, single
// DDPM steps (mean, std, next latent for given noise) and full chains with the documented
// noise stream (docs/RNG.md), on random weights of several shapes (SPEC 2, 3).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "runtime/checkpoint/random_model.h"
#include "runtime/kernels.h"
#include "runtime/policy.h"
#include "runtime/rng.h"

namespace {

using dia::Activation;
using dia::ActorId;
using dia::DiffusionMlpWeights;
using dia::LinearWeights;
using dia::PolicyModel;
using Vec = std::vector<double>;

// ---- Reference network (SPEC 2, DPPO's DiffusionMLP / ResidualMLP / MLP) ----------------
Vec ref_linear(const LinearWeights& w, const Vec& x) {
  Vec y(static_cast<size_t>(w.out));
  for (int r = 0; r < w.out; ++r) {
    double acc = w.bias[static_cast<size_t>(r)];
    for (int c = 0; c < w.in; ++c) acc += double(w.weight[size_t(r) * size_t(w.in) + size_t(c)]) * x[size_t(c)];
    y[size_t(r)] = acc;
  }
  return y;
}
double ref_act(Activation a, double x) {
  if (a == Activation::kReLU) return x > 0 ? x : 0;
  const double sp = x > 30 ? x : std::log1p(std::exp(x));
  return x * std::tanh(sp);
}
Vec ref_eps(const DiffusionMlpWeights& a, const Vec& x, int t, const Vec& obs) {
  const int d = a.time_dim, half = d / 2;
  Vec e(static_cast<size_t>(d));
  for (int i = 0; i < half; ++i) {
    const double f = std::exp(-i * std::log(10000.0) / (half - 1));
    e[size_t(i)] = std::sin(t * f);
    e[size_t(half + i)] = std::cos(t * f);
  }
  Vec h = ref_linear(a.time_fc1, e);
  for (double& v : h) v = ref_act(Activation::kMish, v);
  const Vec temb = ref_linear(a.time_fc2, h);
  Vec in = x;
  in.insert(in.end(), temb.begin(), temb.end());
  in.insert(in.end(), obs.begin(), obs.end());
  const auto& L = a.mlp.layers;
  const Activation act = a.mlp.activation;
  Vec cur = ref_linear(L[0], in);
  if (L.size() == 1) return cur;
  if (a.mlp.residual_style) {
    for (size_t b = 1; b + 1 < L.size(); b += 2) {
      Vec u = cur;
      for (double& v : u) v = ref_act(act, v);
      Vec w = ref_linear(L[b], u);
      for (double& v : w) v = ref_act(act, v);
      const Vec y = ref_linear(L[b + 1], w);
      for (size_t i = 0; i < cur.size(); ++i) cur[i] += y[i];
    }
  } else {
    for (double& v : cur) v = ref_act(act, v);
    for (size_t i = 1; i + 1 < L.size(); ++i) {
      cur = ref_linear(L[i], cur);
      for (double& v : cur) v = ref_act(act, v);
    }
  }
  return ref_linear(L.back(), cur);
}

// ---- Reference DDPM step (SPEC 3), coefficients in double from the stored betas --------
struct RefStep {
  Vec mu, x_next;
  double s;
};
RefStep ref_step(const PolicyModel& m, const DiffusionMlpWeights& actor, const Vec& x, int t, const Vec& obs,
                 const std::vector<float>& noise, bool exploring) {
  const auto& dd = m.ddpm;
  // abar_t = prod_{i<=t} (1 - beta_i) in double (runtime/ddpm.h: the stored float
  // alphas_cumprod are not used).
  double abar_prev = 1.0;
  for (int i = 0; i < t; ++i) abar_prev *= 1.0 - double(dd.betas[size_t(i)]);
  const double beta = dd.betas[size_t(t)], alpha = 1 - beta, abar = abar_prev * alpha;
  const double var = beta * (1 - abar_prev) / (1 - abar);
  const double std_t = std::exp(0.5 * std::log(std::max(var, 1e-20)));
  const double s = exploring ? std::max(std_t, double(dd.min_sampling_denoising_std))
                             : (t == 0 ? 0.0 : std::max(std_t, 1e-3));
  const Vec eps = ref_eps(actor, x, t, obs);
  RefStep r;
  r.s = s;
  for (size_t e = 0; e < x.size(); ++e) {
    double x0 = std::sqrt(1 / abar) * x[e] - std::sqrt(1 / abar - 1) * eps[e];
    x0 = std::clamp(x0, -double(dd.denoised_clip_value), double(dd.denoised_clip_value));
    const double mu = beta * std::sqrt(abar_prev) / (1 - abar) * x0 + (1 - abar_prev) * std::sqrt(alpha) / (1 - abar) * x[e];
    const double z = std::clamp(double(noise[e]), -double(dd.randn_clip_value), double(dd.randn_clip_value));
    r.mu.push_back(mu);
    r.x_next.push_back(mu + s * z);
  }
  return r;
}

// docs/RNG.md, written out again here: draw j of call c, element e: block c, s0 = j,
// s1 = 0x52540000 | (e / 4), lane e % 4 of philox_normal4.
std::vector<float> ref_noise(uint64_t seed, uint64_t call, uint32_t draw, int count) {
  std::vector<float> out(static_cast<size_t>(count));
  for (int e = 0; e < count; e += 4) {
    float w[4];
    dia::philox_normal4(seed, call, draw, 0x52540000u | uint32_t(e / 4), w);
    for (int l = 0; l < 4 && e + l < count; ++l) out[size_t(e + l)] = w[l];
  }
  return out;
}

struct RefChain {
  Vec actions_raw;
  Vec chain;  // (K_ft+1) * A normalised
};
RefChain ref_sample(const PolicyModel& m, uint64_t seed, uint64_t call, const std::vector<float>& obs_raw,
                    bool exploring) {
  const int Do = m.dims.obs_dim, Da = m.dims.action_dim;
  const int A = m.dims.horizon_steps * Da, K = m.ddpm.denoising_steps, Kft = m.ddpm.ft_denoising_steps;
  Vec obs(obs_raw.size());
  for (size_t i = 0; i < obs.size(); ++i) {
    const double mn = m.normalization.obs_min[i % size_t(Do)], mx = m.normalization.obs_max[i % size_t(Do)];
    const double v = mx == mn ? 0.0 : 2 * (obs_raw[i] - mn) / (mx - mn) - 1;
    obs[i] = std::clamp(v, -10.0, 10.0);
  }
  const double rc = m.ddpm.randn_clip_value;
  const std::vector<float> z0 = ref_noise(seed, call, 0, A);
  Vec x(static_cast<size_t>(A));
  for (int e = 0; e < A; ++e) x[size_t(e)] = std::clamp(double(z0[size_t(e)]), -rc, rc);
  RefChain out;
  for (int k = 0; k < K; ++k) {
    const int t = K - 1 - k;
    const DiffusionMlpWeights& actor = t < Kft ? m.actor_finetuned : m.actor_pretrained;
    if (t == Kft - 1) out.chain.insert(out.chain.end(), x.begin(), x.end());
    const RefStep st = ref_step(m, actor, x, t, obs, ref_noise(seed, call, uint32_t(1 + k), A), exploring);
    x = st.x_next;
    if (t < Kft) out.chain.insert(out.chain.end(), x.begin(), x.end());
  }
  if (Kft == 0) out.chain = x;  // the single entry is the final latent
  for (int e = 0; e < A; ++e) {
    double v = x[size_t(e)];
    if (m.ddpm.final_action_clip_value) {
      v = std::clamp(v, -double(*m.ddpm.final_action_clip_value), double(*m.ddpm.final_action_clip_value));
    }
    const double mn = m.normalization.action_min[size_t(e % Da)], mx = m.normalization.action_max[size_t(e % Da)];
    out.actions_raw.push_back((v + 1) / 2 * (mx - mn) + mn);
  }
  return out;
}

// ---- Shapes under test -------------------------------------------------------------------
struct Shape {
  std::string name;
  dia::checkpoint::RandomModelSpec spec;
};

std::vector<Shape> shapes() {
  std::vector<Shape> v;
  {
    Shape s{"residual_relu_avoidlike", {}};
    s.spec.mlp_dims = {64, 64, 64};
    s.spec.activation = Activation::kReLU;
    v.push_back(s);
  }
  {
    Shape s{"residual_mish_To2_allft", {}};
    s.spec.obs_dim = 5;
    s.spec.action_dim = 3;
    s.spec.horizon_steps = 2;
    s.spec.act_steps = 2;
    s.spec.cond_steps = 2;
    s.spec.mlp_dims = {48, 48, 48, 48, 48};
    s.spec.time_dim = 8;
    s.spec.activation = Activation::kMish;
    s.spec.denoising_steps = 10;
    s.spec.ft_denoising_steps = 10;
    v.push_back(s);
  }
  {
    Shape s{"plain_mish_To3_noft_finalclip", {}};
    s.spec.obs_dim = 7;
    s.spec.action_dim = 1;
    s.spec.horizon_steps = 5;
    s.spec.act_steps = 5;
    s.spec.cond_steps = 3;
    s.spec.mlp_dims = {40, 24};
    s.spec.residual_style = false;
    s.spec.time_dim = 32;
    s.spec.activation = Activation::kMish;
    s.spec.denoising_steps = 15;
    s.spec.ft_denoising_steps = 0;
    s.spec.final_action_clip_value = 0.8f;
    v.push_back(s);
  }
  {
    Shape s{"plain_relu_wide_odd", {}};
    s.spec.obs_dim = 3;
    s.spec.action_dim = 4;
    s.spec.horizon_steps = 3;
    s.spec.act_steps = 3;
    s.spec.mlp_dims = {33};
    s.spec.residual_style = false;
    s.spec.time_dim = 6;
    s.spec.activation = Activation::kReLU;
    s.spec.denoising_steps = 8;
    s.spec.ft_denoising_steps = 3;
    v.push_back(s);
  }
  return v;
}

// A model whose fine-tuned actor differs from the pre-trained one and whose normalisation
// is per-dimension (one zero-range observation dimension), so both are exercised.
PolicyModel make_model(const dia::checkpoint::RandomModelSpec& spec, uint64_t seed) {
  PolicyModel m = dia::checkpoint::make_random_model(spec, seed);
  dia::PhiloxStream rng(seed + 100, 7);
  auto perturb = [&](LinearWeights& l) {
    for (float& w : l.weight) w += float(0.05 * (2 * rng.uniform() - 1));
    for (float& b : l.bias) b += float(0.05 * (2 * rng.uniform() - 1));
  };
  perturb(m.actor_finetuned.time_fc1);
  perturb(m.actor_finetuned.time_fc2);
  for (auto& l : m.actor_finetuned.mlp.layers) perturb(l);
  for (size_t d = 0; d < m.normalization.obs_min.size(); ++d) {
    m.normalization.obs_min[d] = -1.0f - 0.5f * float(d);
    m.normalization.obs_max[d] = 2.0f + float(d);
  }
  m.normalization.obs_min[0] = m.normalization.obs_max[0] = 0.25f;  // zero range -> 0
  for (size_t d = 0; d < m.normalization.action_min.size(); ++d) {
    m.normalization.action_min[d] = -0.5f * float(d + 1);
    m.normalization.action_max[d] = 0.3f + float(d);
  }
  return m;
}

std::vector<float> uniform_vec(dia::PhiloxStream& r, size_t n, double lo, double hi) {
  std::vector<float> v(n);
  for (float& x : v) x = float(lo + (hi - lo) * r.uniform());
  return v;
}

class Parity : public ::testing::TestWithParam<int> {};

TEST_P(Parity, EpsPredictionMatchesDoubleReference) {
  const Shape sh = shapes()[size_t(GetParam())];
  const PolicyModel model = make_model(sh.spec, 11);
  std::string err;
  auto policy = dia::Policy::create(model, &err);
  ASSERT_TRUE(policy) << err;
  const int A = policy->action_size(), O = policy->obs_size(), K = policy->denoising_steps();
  const size_t n = 7;
  dia::Session session(*policy, {1, true, int(n)});
  dia::PhiloxStream r(3, 1);
  double max_err = 0;
  for (int actor = 0; actor < 2; ++actor) {
    for (int t : {0, K / 2, K - 1}) {
      const auto x = uniform_vec(r, n * size_t(A), -2, 2);
      const auto obs = uniform_vec(r, n * size_t(O), -1.5, 1.5);
      std::vector<float> eps(n * size_t(A));
      ASSERT_EQ(session.predict_noise(ActorId(actor), n, x.data(), t, obs.data(), eps.data()), dia::Status::kOk);
      const DiffusionMlpWeights& w = actor ? model.actor_finetuned : model.actor_pretrained;
      for (size_t j = 0; j < n; ++j) {
        const Vec xr(x.begin() + long(j * size_t(A)), x.begin() + long((j + 1) * size_t(A)));
        const Vec orr(obs.begin() + long(j * size_t(O)), obs.begin() + long((j + 1) * size_t(O)));
        const Vec ref = ref_eps(w, xr, t, orr);
        for (int e = 0; e < A; ++e) max_err = std::max(max_err, std::abs(ref[size_t(e)] - eps[j * size_t(A) + size_t(e)]));
      }
    }
  }
  EXPECT_LE(max_err, 1e-5) << sh.name;
  // The two actors really differ, so selecting the wrong one would fail the test above.
  const auto x = uniform_vec(r, size_t(A), -1, 1);
  const auto obs = uniform_vec(r, size_t(O), -1, 1);
  std::vector<float> e0(static_cast<size_t>(A)), e1(static_cast<size_t>(A));
  session.predict_noise(ActorId::kPretrained, 1, x.data(), 0, obs.data(), e0.data());
  session.predict_noise(ActorId::kFinetuned, 1, x.data(), 0, obs.data(), e1.data());
  EXPECT_NE(e0, e1);
}

TEST_P(Parity, DenoiseStepMatchesDoubleReference) {
  const Shape sh = shapes()[size_t(GetParam())];
  const PolicyModel model = make_model(sh.spec, 12);
  std::string err;
  auto policy = dia::Policy::create(model, &err);
  ASSERT_TRUE(policy) << err;
  const int A = policy->action_size(), O = policy->obs_size(), K = policy->denoising_steps();
  const size_t n = 5;
  dia::Session session(*policy, {1, false, int(n)});
  dia::PhiloxStream r(4, 1);
  double max_err = 0, max_std_err = 0;
  for (bool exploring : {true, false}) {
    for (int t = 0; t < K; ++t) {
      const ActorId actor = policy->actor_for_t(t);
      const auto x = uniform_vec(r, n * size_t(A), -1.5, 1.5);
      const auto obs = uniform_vec(r, n * size_t(O), -1, 1);
      auto noise = uniform_vec(r, n * size_t(A), -4, 4);  // beyond +-3: exercises the clip
      std::vector<float> xn(n * size_t(A)), mu(n * size_t(A));
      float s = -1;
      ASSERT_EQ(session.denoise_step(actor, n, x.data(), t, obs.data(), noise.data(), xn.data(), mu.data(), &s,
                                     exploring),
                dia::Status::kOk);
      const DiffusionMlpWeights& w = actor == ActorId::kFinetuned ? model.actor_finetuned : model.actor_pretrained;
      for (size_t j = 0; j < n; ++j) {
        const Vec xr(x.begin() + long(j * size_t(A)), x.begin() + long((j + 1) * size_t(A)));
        const Vec orr(obs.begin() + long(j * size_t(O)), obs.begin() + long((j + 1) * size_t(O)));
        const std::vector<float> nz(noise.begin() + long(j * size_t(A)), noise.begin() + long((j + 1) * size_t(A)));
        const RefStep ref = ref_step(model, w, xr, t, orr, nz, exploring);
        max_std_err = std::max(max_std_err, std::abs(ref.s - s));
        for (int e = 0; e < A; ++e) {
          max_err = std::max(max_err, std::abs(ref.mu[size_t(e)] - mu[j * size_t(A) + size_t(e)]));
          max_err = std::max(max_err, std::abs(ref.x_next[size_t(e)] - xn[j * size_t(A) + size_t(e)]));
        }
      }
      if (!exploring && t == 0) {
        EXPECT_EQ(s, 0.0f);
      }
    }
  }
  EXPECT_LE(max_err, 1e-5) << sh.name;
  EXPECT_LE(max_std_err, 1e-6) << sh.name;
}

TEST_P(Parity, FullChainMatchesReferenceSamplerWithDocumentedStream) {
  const Shape sh = shapes()[size_t(GetParam())];
  const PolicyModel model = make_model(sh.spec, 13);
  std::string err;
  auto policy = dia::Policy::create(model, &err);
  ASSERT_TRUE(policy) << err;
  const int A = policy->action_size(), O = policy->obs_size();
  dia::PhiloxStream r(5, 1);
  for (bool deterministic : {true, false}) {
    const uint64_t seed = 0x1234567890ull + (deterministic ? 1 : 0);
    dia::Session session(*policy, {seed, deterministic, 1});
    double max_act = 0, max_chain = 0;
    for (uint64_t call = 0; call < 4; ++call) {
      const auto obs = uniform_vec(r, size_t(O), -3, 3);
      std::vector<float> act(static_cast<size_t>(A)), chain(static_cast<size_t>(policy->chain_size()));
      ASSERT_EQ(session.counter(), call);
      ASSERT_EQ(session.act(obs.data(), act.data(), chain.data()), dia::Status::kOk);
      const RefChain ref = ref_sample(model, seed, call, obs, !deterministic);
      ASSERT_EQ(ref.chain.size(), chain.size());
      for (int e = 0; e < A; ++e) max_act = std::max(max_act, std::abs(ref.actions_raw[size_t(e)] - act[size_t(e)]));
      for (size_t i = 0; i < chain.size(); ++i) max_chain = std::max(max_chain, std::abs(ref.chain[i] - chain[i]));
      if (model.ddpm.final_action_clip_value) {
        for (int e = 0; e < A; ++e) {
          const int d = e % policy->action_dim();
          const float mn = model.normalization.action_min[size_t(d)], mx = model.normalization.action_max[size_t(d)];
          const float c = *model.ddpm.final_action_clip_value;
          EXPECT_GE(act[size_t(e)], (1 - c) / 2 * (mx - mn) + mn - 1e-5f);
          EXPECT_LE(act[size_t(e)], (1 + c) / 2 * (mx - mn) + mn + 1e-5f);
        }
      }
    }
    // Errors compound over K float steps; 1e-4 is still far below any visible change.
    EXPECT_LE(max_act, 1e-4) << sh.name << " deterministic=" << deterministic;
    EXPECT_LE(max_chain, 1e-4) << sh.name << " deterministic=" << deterministic;
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, Parity, ::testing::Range(0, int(shapes().size())),
                         [](const ::testing::TestParamInfo<int>& i) { return shapes()[size_t(i.param)].name; });

TEST(Normalization, MatchesSpecSection1) {
  dia::checkpoint::RandomModelSpec spec;
  spec.mlp_dims = {16, 16, 16};
  PolicyModel m = make_model(spec, 1);
  auto policy = dia::Policy::create(m, nullptr);
  ASSERT_TRUE(policy);
  const std::vector<float> raw = {5.0f, -1.5f, 1000.0f, 0.5f};  // dim 0 has zero range
  std::vector<float> n(4);
  policy->normalize_obs(1, raw.data(), n.data());
  EXPECT_EQ(n[0], 0.0f);
  EXPECT_NEAR(n[1], 2 * (-1.5 - (-1.5)) / (3.0 - (-1.5)) - 1, 1e-6);
  EXPECT_EQ(n[2], 10.0f);  // clipped
  EXPECT_NEAR(n[3], 2 * (0.5 - (-2.5)) / (5.0 - (-2.5)) - 1, 1e-6);
  const std::vector<float> a = {-1, 1, 0, 0.5f, 1, -1, 0.25f, 0};
  std::vector<float> raw_a(8), back(8);
  policy->unnormalize_action(1, a.data(), raw_a.data());
  EXPECT_FLOAT_EQ(raw_a[0], m.normalization.action_min[0]);
  EXPECT_FLOAT_EQ(raw_a[1], m.normalization.action_max[1]);
  policy->normalize_action(1, raw_a.data(), back.data());
  for (size_t i = 0; i < 8; ++i) EXPECT_NEAR(back[i], a[i], 1e-6);
}

TEST(Kernels, MishMatchesDefinition) {
  double max_err = 0;
  for (double x = -100; x <= 100; x += 0.0137) {
    const double ref = ref_act(Activation::kMish, x);
    max_err = std::max(max_err, std::abs(ref - dia::kernels::mish_kernel_scalar(float(x))) / std::max(1.0, std::abs(ref)));
  }
  EXPECT_LE(max_err, 2e-6);
}

TEST(Policy, RejectsInvalidModels) {
  dia::checkpoint::RandomModelSpec spec;
  spec.mlp_dims = {16, 16, 16};
  PolicyModel m = dia::checkpoint::make_random_model(spec, 2);
  m.actor_finetuned.mlp.layers[1].weight.pop_back();
  std::string err;
  dia::Status st = dia::Status::kOk;
  EXPECT_EQ(dia::Policy::create(m, &err, &st), nullptr);
  EXPECT_EQ(st, dia::Status::kBadCheckpoint);
  EXPECT_FALSE(err.empty());
}

}  // namespace

namespace {

// docs/RNG.md's worked example, so the document cannot drift from the code: Random123's
// known answer for Philox4x32-10, and the first normals of a seed-0 session (%.9g
// round-trips a float exactly).
TEST(NoiseStream, MatchesDocumentedWorkedExample) {
  const auto kat = dia::philox4x32_10({0, 0, 0, 0}, {0, 0});
  EXPECT_EQ(kat[0], 0x6627e8d5u);
  EXPECT_EQ(kat[1], 0xe169c58du);
  EXPECT_EQ(kat[2], 0xbc57ac4cu);
  EXPECT_EQ(kat[3], 0x9b00dbd8u);
  const auto w = dia::philox4x32_10({0, 0, 0, 0x52540000u}, dia::philox_key(0));
  EXPECT_EQ(w[0], 0xbe7097c7u);
  EXPECT_EQ(w[3], 0x11b5d4f7u);
  float x[8], z[8], c1[8];
  dia::runtime_noise(0, 0, 0, 8, x);
  dia::runtime_noise(0, 0, 1, 8, z);
  dia::runtime_noise(0, 1, 0, 8, c1);
  const float ex[8] = {-0.0798951536f, 0.765048504f, 1.88579357f, 0.875559568f,
                       -1.3301605f,    0.0581085496f, 1.12840271f, 0.704280913f};
  const float ez[8] = {0.204474106f, -0.00172837009f, 0.743513703f, -0.538506329f,
                       1.38124466f,  -0.211670265f,   0.225501373f, -0.597521663f};
  const float ec[8] = {0.452061951f, -0.34288007f, -0.296741605f, 0.895762324f,
                       -0.57024318f, 0.0684987754f, -0.188736975f, 0.774484932f};
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(x[i], ex[i]) << i;
    EXPECT_EQ(z[i], ez[i]) << i;
    EXPECT_EQ(c1[i], ec[i]) << i;
  }
  // And the sampler really starts from these: a seed-0 chain with K = 1 in deterministic
  // mode is x_0 = mu(x_K) with x_K the draw-0 values, which predict_noise + the step
  // reproduce.
  dia::checkpoint::RandomModelSpec spec;
  spec.mlp_dims = {16, 16, 16};
  spec.denoising_steps = 1;
  spec.ft_denoising_steps = 0;
  auto policy = dia::Policy::create(dia::checkpoint::make_random_model(spec, 3), nullptr);
  ASSERT_TRUE(policy);
  dia::Session s(*policy, {0, true, 1});
  const float obs_n[4] = {0, 0, 0, 0};
  std::vector<float> act(8), chain(8), stepped(8);
  ASSERT_EQ(s.act_batch_normalized(1, obs_n, act.data(), chain.data()), dia::Status::kOk);
  const float zero[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  ASSERT_EQ(s.denoise_step(dia::ActorId::kPretrained, 1, ex, 0, obs_n, zero, stepped.data(), nullptr, nullptr,
                           false),
            dia::Status::kOk);
  EXPECT_EQ(act, stepped);
}

}  // namespace
