// The schema-version-2 network features (DPPO's cond_mlp, use_layernorm, the other
// activations, DPPO's obs scaling; dia_checkpoint.fbs): round trip, validation messages,
// and the runtime contract for them (a batch equals single calls bit for bit; act
// allocates nothing). Their numerics against torch are tests/dppo/test_import_dppo.py's.
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "dia_checkpoint_generated.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "runtime/policy.h"
#include "tests/common/alloc_hooks.h"  // counting operator new/malloc in this binary

namespace dia {
namespace {


LinearWeights random_linear(int in, int out, std::mt19937& g) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const float s = 1.0f / std::sqrt(static_cast<float>(in));
  LinearWeights l;
  l.in = in;
  l.out = out;
  for (int i = 0; i < in * out; ++i) l.weight.push_back(s * u(g));
  for (int i = 0; i < out; ++i) l.bias.push_back(s * u(g));
  return l;
}

LayerNormWeights random_norm(int w, float eps, std::mt19937& g) {
  std::normal_distribution<float> n(0.0f, 0.2f);
  LayerNormWeights ln;
  ln.eps = eps;
  for (int i = 0; i < w; ++i) ln.weight.push_back(1.0f + n(g));
  for (int i = 0; i < w; ++i) ln.bias.push_back(n(g));
  return ln;
}

// A FurnitureBench-shaped actor: encoder O -> 12 -> 6, residual head of width h with
// LayerNorm, activation `act`.
void add_v2_actor(DiffusionMlpWeights& a, int A, int O, int h, Activation act, bool residual,
                  std::mt19937& g) {
  const int d = a.time_dim;
  MlpWeights cond;
  cond.residual_style = false;
  cond.activation = act;
  cond.layers = {random_linear(O, 12, g), random_linear(12, 6, g)};
  a.cond_mlp = cond;
  MlpWeights m;
  m.activation = act;
  m.residual_style = residual;
  m.layers.push_back(random_linear(A + d + 6, h, g));
  const int hidden = residual ? 4 : 2;  // residual: 2 blocks; MLP: h -> h -> h
  for (int i = 0; i < hidden; ++i) m.layers.push_back(random_linear(h, h, g));
  m.layers.push_back(random_linear(h, A, g));
  const size_t norms = residual ? m.layers.size() - 2 : m.layers.size() - 1;
  for (size_t i = 0; i < norms; ++i)
    m.layer_norms.push_back(random_norm(h, residual ? 1e-6f : 1e-5f, g));
  a.mlp = m;
}

PolicyModel v2_model(Activation act, bool residual, uint64_t seed = 3) {
  checkpoint::RandomModelSpec s;
  s.obs_dim = 7, s.action_dim = 3, s.horizon_steps = 4, s.cond_steps = 2, s.act_steps = 2;
  s.denoising_steps = 12, s.ft_denoising_steps = 4;
  s.mlp_dims = {8, 8, 8};
  PolicyModel m = checkpoint::make_random_model(s, seed);
  std::mt19937 g(static_cast<uint32_t>(seed));
  const int A = 12, O = 14;
  add_v2_actor(m.actor_pretrained, A, O, 40, act, residual, g);
  add_v2_actor(m.actor_finetuned, A, O, 40, act, residual, g);
  m.normalization.obs_scaling = ObsScaling::kDppoEpsilon;
  // The writer stores the oldest version that holds the model: these features need 2 (and
  // nothing here needs 3's bf16 weights), so 2 is what a round trip gives back.
  m.schema_version = 2;
  return m;
}

TEST(SchemaV2, RoundTripsEveryNewField) {
  for (Activation act :
       {Activation::kGELU, Activation::kELU, Activation::kTanh, Activation::kSoftplus}) {
    for (bool residual : {true, false}) {
      const PolicyModel m = v2_model(act, residual);
      std::string error;
      ASSERT_TRUE(checkpoint::validate(m, &error)) << error;
      PolicyModel back;
      const std::vector<uint8_t> bytes = checkpoint::serialize(m);
      ASSERT_TRUE(checkpoint::parse(bytes.data(), bytes.size(), &back, &error)) << error;
      std::string where;
      EXPECT_TRUE(checkpoint::models_equal(m, back, &where)) << where;
      EXPECT_EQ(back.schema_version, 2u);
      ASSERT_TRUE(back.actor_finetuned.cond_mlp);
      EXPECT_EQ(back.normalization.obs_scaling, ObsScaling::kDppoEpsilon);
    }
  }
}

TEST(SchemaV2, EachNewFeatureNeedsVersion2) {
  checkpoint::RandomModelSpec s;
  s.mlp_dims = {8, 8, 8};
  s.with_value = true;
  const PolicyModel plain = checkpoint::make_random_model(s, 4);
  ASSERT_EQ(checkpoint::required_schema_version(plain), 1u);
  PolicyModel m = plain;
  m.normalization.obs_scaling = ObsScaling::kDppoEpsilon;
  EXPECT_EQ(checkpoint::required_schema_version(m), 2u);
  m = plain;
  m.critics->value->activation = Activation::kTanh;
  EXPECT_EQ(checkpoint::required_schema_version(m), 2u);
  m = plain;
  m.critics->value->layer_norms.push_back({std::vector<float>(8, 1.f), std::vector<float>(8, 0.f), 1e-5f});
  EXPECT_EQ(checkpoint::required_schema_version(m), 2u);
  EXPECT_EQ(checkpoint::required_schema_version(v2_model(Activation::kGELU, true)), 2u);
  // And the file says so: serialize writes the required version.
  PolicyModel back;
  std::string error;
  const std::vector<uint8_t> bytes = checkpoint::serialize(plain);
  ASSERT_TRUE(checkpoint::parse(bytes.data(), bytes.size(), &back, &error)) << error;
  EXPECT_EQ(back.schema_version, 1u);
}

TEST(SchemaV2, ValidationNamesTheField) {
  std::string error;
  PolicyModel m = v2_model(Activation::kGELU, true);
  m.actor_finetuned.mlp.layer_norms.pop_back();
  EXPECT_FALSE(checkpoint::validate(m, &error));
  EXPECT_NE(error.find("actor_finetuned.mlp.layer_norms"), std::string::npos) << error;

  m = v2_model(Activation::kGELU, true);
  m.actor_pretrained.mlp.layer_norms[1].bias.resize(3);
  EXPECT_FALSE(checkpoint::validate(m, &error));
  EXPECT_NE(error.find("actor_pretrained.mlp.layer_norms[1].bias"), std::string::npos) << error;

  m = v2_model(Activation::kGELU, true);
  m.actor_pretrained.mlp.layer_norms[0].eps = 0.0f;
  EXPECT_FALSE(checkpoint::validate(m, &error));
  EXPECT_NE(error.find("actor_pretrained.mlp.layer_norms[0].eps"), std::string::npos) << error;

  m = v2_model(Activation::kGELU, true);
  m.actor_finetuned.cond_mlp.reset();
  EXPECT_FALSE(checkpoint::validate(m, &error));
  EXPECT_NE(error.find("actor_finetuned"), std::string::npos) << error;

  m = v2_model(Activation::kGELU, true);
  m.actor_pretrained.cond_mlp->residual_style = true;
  EXPECT_FALSE(checkpoint::validate(m, &error));
  EXPECT_NE(error.find("actor_pretrained.cond_mlp.residual_style"), std::string::npos) << error;

  m = v2_model(Activation::kGELU, true);
  m.normalization.obs_scaling = static_cast<ObsScaling>(7);
  EXPECT_FALSE(checkpoint::validate(m, &error));
  EXPECT_NE(error.find("normalization.obs_scaling"), std::string::npos) << error;

  m = v2_model(Activation::kGELU, true);
  m.actor_pretrained.mlp.activation = static_cast<Activation>(9);
  EXPECT_FALSE(checkpoint::validate(m, &error));
  EXPECT_NE(error.find("actor_pretrained.mlp.activation"), std::string::npos) << error;
}

TEST(SchemaV2, PlainModelHasNoVersion2Fields) {
  // A model without the new features serialises exactly as before apart from the version
  // number: the fields stay absent (FlatBuffers stores neither empty options nor defaults).
  checkpoint::RandomModelSpec s;
  s.mlp_dims = {16, 16, 16};
  PolicyModel m = checkpoint::make_random_model(s, 1);
  std::vector<uint8_t> bytes = checkpoint::serialize(m);
  PolicyModel back;
  std::string error;
  ASSERT_TRUE(checkpoint::parse(bytes.data(), bytes.size(), &back, &error)) << error;
  EXPECT_FALSE(back.actor_pretrained.cond_mlp);
  EXPECT_TRUE(back.actor_pretrained.mlp.layer_norms.empty());
  EXPECT_EQ(back.normalization.obs_scaling, ObsScaling::kMinMaxClip);
}

TEST(SchemaV2, Version1FileLoadsAndActsUnchanged) {
  // The writer stores the oldest version that holds the model: a plain model is written
  // as version 1, byte for byte as before schema 2, so older readers keep loading it. The
  // same bytes with the version patched to 2 (a version-2 file without the new fields)
  // load as the same model and act bit-identically.
  checkpoint::RandomModelSpec s;
  s.mlp_dims = {16, 16, 16};
  s.with_value = true;
  const PolicyModel m = checkpoint::make_random_model(s, 2);
  EXPECT_EQ(checkpoint::required_schema_version(m), 1u);
  const std::vector<uint8_t> bytes = checkpoint::serialize(m);
  std::vector<uint64_t> v2((bytes.size() + 7) / 8);
  std::memcpy(v2.data(), bytes.data(), bytes.size());
  auto* buf = reinterpret_cast<uint8_t*>(v2.data());
  auto* root = flatbuffers::GetMutableRoot<flatbuffers::Table>(buf);
  ASSERT_TRUE(root->SetField<uint32_t>(dia_fb::Checkpoint::VT_SCHEMA_VERSION, 2, 0));
  ASSERT_TRUE(checkpoint::detail::reseal(buf, bytes.size()));
  PolicyModel a, b;
  std::string error;
  ASSERT_TRUE(checkpoint::parse(bytes.data(), bytes.size(), &a, &error)) << error;
  ASSERT_TRUE(checkpoint::parse(buf, bytes.size(), &b, &error)) << error;
  EXPECT_EQ(a.schema_version, 1u);
  EXPECT_EQ(b.schema_version, 2u);
  b.schema_version = 1;
  std::string where;
  EXPECT_TRUE(checkpoint::models_equal(a, b, &where)) << where;
  auto pa = Policy::create(a, nullptr), pb = Policy::create(b, nullptr);
  ASSERT_TRUE(pa && pb);
  SessionOptions o;
  o.deterministic = false;
  Session sa(*pa, o), sb(*pb, o);
  std::vector<float> obs(4, 0.25f), x(8), y(8);
  for (int i = 0; i < 5; ++i) {
    ASSERT_EQ(sa.act(obs.data(), x.data()), Status::kOk);
    ASSERT_EQ(sb.act(obs.data(), y.data()), Status::kOk);
    EXPECT_EQ(std::memcmp(x.data(), y.data(), sizeof(float) * 8), 0);
  }
}

TEST(RuntimeV2, BatchEqualsSingleCallsBitForBit) {
  for (bool residual : {true, false}) {
    auto policy = Policy::create(v2_model(Activation::kMish, residual), nullptr);
    ASSERT_TRUE(policy);
    const int n = 7, O = policy->obs_size(), A = policy->action_size();
    std::vector<float> obs(static_cast<size_t>(n * O));
    for (size_t i = 0; i < obs.size(); ++i)
      obs[i] = static_cast<float>((i * 37) % 23) * 0.1f - 1.0f;
    for (bool det : {true, false}) {
      SessionOptions o;
      o.seed = 9;
      o.deterministic = det;
      o.max_batch = n;
      Session batch(*policy, o), single(*policy, o);
      std::vector<float> a(static_cast<size_t>(n * A)), b(static_cast<size_t>(A));
      ASSERT_EQ(batch.act_batch(static_cast<size_t>(n), obs.data(), a.data(), nullptr),
                Status::kOk);
      for (int j = 0; j < n; ++j) {
        ASSERT_EQ(single.act(obs.data() + j * O, b.data()), Status::kOk);
        EXPECT_EQ(std::memcmp(b.data(), a.data() + j * A, sizeof(float) * A), 0) << "sample " << j;
      }
    }
  }
}

TEST(RuntimeV2, ActAllocatesNothing) {
#ifdef DIA_TEST_ASAN
  GTEST_SKIP() << "allocation counting is exact only without AddressSanitizer";
#endif
  auto policy = Policy::create(v2_model(Activation::kGELU, true), nullptr);
  ASSERT_TRUE(policy);
  SessionOptions o;
  o.deterministic = false;
  o.max_batch = 4;
  Session s(*policy, o);
  std::vector<float> obs(static_cast<size_t>(4 * policy->obs_size()), 0.3f);
  std::vector<float> act(static_cast<size_t>(4 * policy->action_size()));
  std::vector<float> chain(static_cast<size_t>(4 * policy->chain_size()));
  alloc_hooks::g_allocs = 0;
  alloc_hooks::g_counting = true;
  for (int i = 0; i < 20; ++i) {
    s.act(obs.data(), act.data(), chain.data());
    s.act_batch(4, obs.data(), act.data(), chain.data());
  }
  alloc_hooks::g_counting = false;
  EXPECT_EQ(alloc_hooks::g_allocs.load(), 0);
}

TEST(RuntimeV2, DppoObsScalingIsTheWrappersFormulaWithoutClip) {
  PolicyModel m = v2_model(Activation::kMish, true);
  m.normalization.obs_min.assign(7, -1.0f);
  m.normalization.obs_max.assign(7, 3.0f);
  auto policy = Policy::create(m, nullptr);
  ASSERT_TRUE(policy);
  std::vector<float> raw(14), out(14);
  for (int i = 0; i < 14; ++i) raw[static_cast<size_t>(i)] = -60.0f + 9.0f * static_cast<float>(i);
  policy->normalize_obs(1, raw.data(), out.data());
  for (int i = 0; i < 14; ++i) {
    const float x = raw[static_cast<size_t>(i)];
    EXPECT_EQ(out[static_cast<size_t>(i)], 2.0f * ((x - -1.0f) / (3.0f - -1.0f + 1e-6f) - 0.5f));
  }
  EXPECT_LT(out[0], -10.0f);  // not clipped at +-10, unlike SPEC 1's map
}

}  // namespace
}  // namespace dia
