// Loading bad checkpoints: every failure is `false` plus a message naming the problem, and
// nothing crashes (the ASan+UBSan tree runs this too). Issue 2, sections 2 and 6.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "dia_checkpoint_generated.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "runtime/rng.h"
#include "test_checkpoint_common.h"

namespace dia::checkpoint {
namespace {

namespace fb = ::dia_fb;
using testing::AlignedBytes;
using testing::small_full_model;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

TEST(CheckpointBadInput, EmptyAndNullBuffers) {
  PolicyModel out;
  std::string error;
  EXPECT_FALSE(parse(nullptr, 0, &out, &error));
  EXPECT_FALSE(error.empty());
  error.clear();
  EXPECT_FALSE(parse(nullptr, 100, &out, &error));
  EXPECT_NE(error.find("NULL"), std::string::npos) << error;
  const std::vector<uint8_t> b = serialize(small_full_model());
  error.clear();
  EXPECT_FALSE(parse(b.data(), 0, &out, &error));
  EXPECT_FALSE(error.empty());
  error.clear();
  EXPECT_FALSE(parse(b.data(), b.size(), nullptr, &error));
  EXPECT_FALSE(error.empty());
  EXPECT_FALSE(parse(b.data(), 3, &out, nullptr));  // a NULL error pointer is allowed
  EXPECT_TRUE(parse(b.data(), b.size(), &out, nullptr));
}

TEST(CheckpointBadInput, WrongIdentifierIsNamed) {
  std::vector<uint8_t> b = serialize(small_full_model());
  b[5] = 'X';
  PolicyModel out;
  std::string error;
  EXPECT_FALSE(parse(b.data(), b.size(), &out, &error));
  EXPECT_NE(error.find("DXA1"), std::string::npos) << error;
  EXPECT_NE(error.find("expected 'DIA1'"), std::string::npos) << error;
}

TEST(CheckpointBadInput, EveryTruncationFails) {
  const std::vector<uint8_t> b = serialize(small_full_model());
  AlignedBytes a(b);
  PolicyModel out;
  for (size_t len = 0; len < b.size(); ++len) {
    std::string error;
    ASSERT_FALSE(parse(a.data(), len, &out, &error))
        << "truncated to " << len << " of " << b.size();
    ASSERT_FALSE(error.empty()) << len;
  }
}

TEST(CheckpointBadInput, EverySingleBitFlipFails) {
  // CRC-32 detects every single-bit error, in weights as much as in offsets.
  const std::vector<uint8_t> b = serialize(small_full_model());
  AlignedBytes a(b);
  PolicyModel out;
  size_t checksum_failures = 0;
  for (size_t byte = 0; byte < b.size(); ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      a.data()[byte] ^= static_cast<uint8_t>(1u << bit);
      std::string error;
      const bool ok = parse(a.data(), a.size, &out, &error);
      a.data()[byte] ^= static_cast<uint8_t>(1u << bit);
      ASSERT_FALSE(ok) << "flip of byte " << byte << " bit " << bit << " accepted";
      ASSERT_FALSE(error.empty());
      checksum_failures += error.find("checksum") != std::string::npos;
    }
  }
  // Most flips land in float data, which only the checksum can see.
  EXPECT_GT(checksum_failures, b.size() * 8 / 2);
}

TEST(CheckpointBadInput, RandomBytesFail) {
  PhiloxStream rng(2024, 1);
  PolicyModel out;
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<uint64_t> storage(1 + rng.below(512));
    auto* p = reinterpret_cast<uint8_t*>(storage.data());
    const size_t size = storage.size() * 8 - rng.below(8);
    for (size_t i = 0; i < size; ++i) p[i] = static_cast<uint8_t>(rng.next_u32());
    if (trial % 2 == 1 && size >= 8) std::memcpy(p + 4, "DIA1", 4);  // get past the identifier
    std::string error;
    ASSERT_FALSE(parse(p, size, &out, &error)) << trial;
    ASSERT_FALSE(error.empty());
  }
}

TEST(CheckpointBadInput, MissingTablesAreNamed) {
  // Well-formed FlatBuffers, correct checksum, but a required part absent.
  for (int missing = 0; missing < 2; ++missing) {
    flatbuffers::FlatBufferBuilder fbb;
    const auto md = fb::CreateMetadata(fbb);
    fbb.ForceDefaults(true);
    const auto root = fb::CreateCheckpoint(fbb, kSchemaVersion, missing == 0 ? 0 : md, 0, 0, 0, 0,
                                           0, 0, /*checksum=*/0);
    fb::FinishCheckpointBuffer(fbb, root);
    AlignedBytes a(
        std::vector<uint8_t>(fbb.GetBufferPointer(), fbb.GetBufferPointer() + fbb.GetSize()));
    ASSERT_TRUE(detail::reseal(a.data(), a.size));
    PolicyModel out;
    std::string error;
    EXPECT_FALSE(parse(a.data(), a.size, &out, &error));
    EXPECT_EQ(error, missing == 0 ? "metadata: missing" : "dimensions: missing");
  }
}

TEST(CheckpointBadInput, MissingChecksumIsNamed) {
  flatbuffers::FlatBufferBuilder fbb;
  const auto root = fb::CreateCheckpoint(fbb, kSchemaVersion);  // checksum 0 = default: absent
  fb::FinishCheckpointBuffer(fbb, root);
  PolicyModel out;
  std::string error;
  AlignedBytes a(
      std::vector<uint8_t>(fbb.GetBufferPointer(), fbb.GetBufferPointer() + fbb.GetSize()));
  EXPECT_FALSE(parse(a.data(), a.size, &out, &error));
  EXPECT_EQ(error, "checksum: missing");
}

TEST(CheckpointBadInput, SharedVectorsCannotAmplifyIntoHugeAllocations) {
  // FlatBuffers tables may share one vector. 258 references to one 16 KB Linear would
  // decode into 4 MB from a 17 KB file; the decoder caps the expansion (4x the file's
  // floats plus slack) before allocating.
  flatbuffers::FlatBufferBuilder fbb;
  const std::vector<float> w(4000, 0.01f), bias(8, 0.0f);
  const auto shared = fb::CreateLinear(fbb, 500, 8, fbb.CreateVector(w), fbb.CreateVector(bias));
  const std::vector<flatbuffers::Offset<fb::Linear>> layers(256, shared);
  const auto mlp = fb::CreateMlp(fbb, fb::Activation::Mish, true, fbb.CreateVector(layers));
  const auto actor = fb::CreateDiffusionMlp(fbb, 4, shared, shared, mlp);
  const auto md = fb::CreateMetadata(fbb);
  const auto dims = fb::CreateDimensions(fbb, 3, 2, 2, 2, 1);
  const auto norm = fb::CreateNormalization(fbb);
  const auto ddpm = fb::CreateDdpm(fbb, 4, 2);
  fbb.ForceDefaults(true);
  const auto root = fb::CreateCheckpoint(fbb, kSchemaVersion, md, dims, norm, ddpm, actor, actor, 0,
                                         /*checksum=*/0);
  fb::FinishCheckpointBuffer(fbb, root);
  AlignedBytes a(
      std::vector<uint8_t>(fbb.GetBufferPointer(), fbb.GetBufferPointer() + fbb.GetSize()));
  ASSERT_TRUE(detail::reseal(a.data(), a.size));
  ASSERT_LT(a.size, 20000u);
  PolicyModel out;
  std::string error;
  EXPECT_FALSE(parse(a.data(), a.size, &out, &error));
  EXPECT_NE(error.find("floats in total"), std::string::npos) << error;
}

// One semantic violation: applied to a valid model, written without checks, then both
// validate() and parse() must reject it with a message containing `expect`.
struct Violation {
  const char* name;
  std::function<void(PolicyModel&)> apply;
  const char* expect;
};

const std::vector<Violation>& violations() {
  static const std::vector<Violation> v = {
      {"nan_weight", [](PolicyModel& m) { m.actor_finetuned.mlp.layers[1].weight[5] = kNaN; },
       "actor_finetuned.mlp.layers[1].weight[5]: not finite"},
      {"inf_bias", [](PolicyModel& m) { m.actor_pretrained.time_fc1.bias[0] = -kInf; },
       "actor_pretrained.time_fc1.bias[0]: not finite"},
      {"short_weight", [](PolicyModel& m) { m.actor_finetuned.mlp.layers[2].weight.resize(10); },
       "actor_finetuned.mlp.layers[2].weight: expected 64 floats, got 10"},
      {"long_bias", [](PolicyModel& m) { m.actor_pretrained.mlp.layers[3].bias.push_back(0); },
       "actor_pretrained.mlp.layers[3].bias: expected 4 floats, got 5"},
      {"layer_in_mismatch",
       [](PolicyModel& m) {
         auto& l = m.actor_pretrained.mlp.layers[0];
         l.in += 1;
         l.weight.resize(static_cast<size_t>(l.in * l.out));
       },
       "actor_pretrained.mlp.layers[0].in: expected input width 14, got 15"},
      {"last_out_mismatch",
       [](PolicyModel& m) {
         auto& l = m.actor_pretrained.mlp.layers[3];
         l.out = 5;
         l.weight.resize(40);
         l.bias.resize(5);
       },
       "actor_pretrained.mlp.layers[3].out: expected output width 4, got 5"},
      {"chain_break",
       [](PolicyModel& m) {
         auto& l = m.actor_pretrained.mlp.layers[2];
         l.in = 7;
         l.weight.resize(56);
       },
       "actor_pretrained.mlp.layers[2].in: expected 8 (= layers[1].out), got 7"},
      {"residual_odd_layers",
       [](PolicyModel& m) {
         for (auto* a : {&m.actor_pretrained, &m.actor_finetuned})
           a->mlp.layers.erase(a->mlp.layers.begin() + 1);
       },
       "actor_pretrained.mlp.layers: residual_style needs"},
      {"residual_not_square",
       [](PolicyModel& m) {
         auto& ls = m.actor_pretrained.mlp.layers;
         ls[1].out = 6, ls[1].weight.resize(48), ls[1].bias.resize(6);
         ls[2].in = 6, ls[2].weight.resize(48);
       },
       "actor_pretrained.mlp.layers[1].out: residual blocks are h x h with h = 8, got 6"},
      {"empty_mlp", [](PolicyModel& m) { m.actor_finetuned.mlp.layers.clear(); },
       "actor_finetuned.mlp.layers: empty"},
      {"finetuned_other_activation",
       [](PolicyModel& m) { m.actor_finetuned.mlp.activation = Activation::kReLU; },
       "actor_finetuned.mlp.activation: differs"},
      {"finetuned_other_width",
       [](PolicyModel& m) {
         RandomModelSpec s = testing::small_full_spec();
         s.mlp_dims = {6, 6, 6};
         m.actor_finetuned = make_random_model(s, 3).actor_finetuned;
       },
       "actor_finetuned.mlp.layers[0]: 6x14 vs 8x14"},
      {"time_dim_odd", [](PolicyModel& m) { m.actor_pretrained.time_dim = 5; },
       "actor_pretrained.time_dim: must be even"},
      {"time_dim_too_small", [](PolicyModel& m) { m.actor_pretrained.time_dim = 2; },
       "actor_pretrained.time_dim: must be in [4, 4096], got 2"},
      {"time_fc_shape", [](PolicyModel& m) { m.actor_finetuned.time_fc2.out = 3; },
       "actor_finetuned.time_fc2.out: expected 4, got 3"},
      {"k_ft_above_k", [](PolicyModel& m) { m.ddpm.ft_denoising_steps = 5; },
       "ddpm.ft_denoising_steps: must be in [0, 4], got 5"},
      {"k_ft_negative", [](PolicyModel& m) { m.ddpm.ft_denoising_steps = -1; },
       "ddpm.ft_denoising_steps: must be in [0, 4], got -1"},
      {"k_zero", [](PolicyModel& m) { m.ddpm.denoising_steps = 0; },
       "ddpm.denoising_steps: must be in [1, 10000], got 0"},
      {"k_huge", [](PolicyModel& m) { m.ddpm.denoising_steps = 20000; },
       "ddpm.denoising_steps: must be in [1, 10000], got 20000"},
      {"betas_length", [](PolicyModel& m) { m.ddpm.betas.pop_back(); },
       "ddpm.betas: expected 4 floats, got 3"},
      {"beta_one", [](PolicyModel& m) { m.ddpm.betas[2] = 1.0f; },
       "ddpm.betas[2]: must be in (0, 1), got 1"},
      {"abar_zero", [](PolicyModel& m) { m.ddpm.alphas_cumprod[3] = 0.0f; },
       "ddpm.alphas_cumprod[3]: must be in (0, 1), got 0"},
      {"abar_prev_nan", [](PolicyModel& m) { m.ddpm.alphas_cumprod_prev[1] = kNaN; },
       "ddpm.alphas_cumprod_prev[1]: not finite"},
      {"obs_min_gt_max", [](PolicyModel& m) { m.normalization.obs_min[1] = 2.0f; },
       "normalization.obs_min[1]: min 2 > max 1"},
      {"obs_min_length", [](PolicyModel& m) { m.normalization.obs_min.resize(6); },
       "normalization.obs_min: expected 3 floats, got 6"},
      {"action_max_nan", [](PolicyModel& m) { m.normalization.action_max[0] = kNaN; },
       "normalization.action_max[0]: not finite"},
      {"obs_dim_zero", [](PolicyModel& m) { m.dims.obs_dim = 0; },
       "dimensions.obs_dim: must be in [1, 4096], got 0"},
      {"obs_dim_huge", [](PolicyModel& m) { m.dims.obs_dim = 5000; },
       "dimensions.obs_dim: must be in [1, 4096], got 5000"},
      {"action_dim_negative", [](PolicyModel& m) { m.dims.action_dim = -2; },
       "dimensions.action_dim: must be in [1, 1024], got -2"},
      {"act_steps_above_horizon", [](PolicyModel& m) { m.dims.act_steps = 3; },
       "dimensions.act_steps: must be in [1, 2], got 3"},
      {"cond_steps_zero", [](PolicyModel& m) { m.dims.cond_steps = 0; },
       "dimensions.cond_steps: must be in [1, 64], got 0"},
      {"chunk_too_large",
       [](PolicyModel& m) {
         m.dims.horizon_steps = 1024;
         m.dims.action_dim = 1024;
       },
       "dimensions.horizon_steps*action_dim: must be in [1, 65536], got 1048576"},
      {"randn_clip_zero", [](PolicyModel& m) { m.ddpm.randn_clip_value = 0.0f; },
       "ddpm.randn_clip_value: must be finite and > 0, got 0"},
      {"denoised_clip_nan", [](PolicyModel& m) { m.ddpm.denoised_clip_value = kNaN; },
       "ddpm.denoised_clip_value: must be finite and > 0"},
      {"final_clip_negative", [](PolicyModel& m) { m.ddpm.final_action_clip_value = -1.0f; },
       "ddpm.final_action_clip_value: must be finite and > 0, got -1"},
      {"min_std_negative", [](PolicyModel& m) { m.ddpm.min_sampling_denoising_std = -0.1f; },
       "ddpm.min_sampling_denoising_std: must be finite and >= 0"},
      {"logprob_std_inf", [](PolicyModel& m) { m.ddpm.min_logprob_denoising_std = kInf; },
       "ddpm.min_logprob_denoising_std: must be finite and >= 0"},
      {"value_output_two",
       [](PolicyModel& m) {
         auto& l = m.critics->value->layers.back();
         l.out = 2, l.weight.resize(static_cast<size_t>(2 * l.in)), l.bias.resize(2);
       },
       "critics.value.layers[1].out: expected output width 1, got 2"},
      {"q_head_input",
       [](PolicyModel& m) {
         auto& l = m.critics->q_heads[1].layers[0];
         l.in = 6, l.weight.resize(static_cast<size_t>(6 * l.out));  // obs only, no chunk
       },
       "critics.q_heads[1].layers[0].in: expected input width 10, got 6"},
      {"q_target_count", [](PolicyModel& m) { m.critics->q_target_heads.pop_back(); },
       "critics.q_target_heads: expected 0 or 2 (as q_heads), got 1"},
      {"q_target_nan",
       [](PolicyModel& m) { m.critics->q_target_heads[0].layers[1].bias[0] = kNaN; },
       "critics.q_target_heads[0].layers[1].bias[0]: not finite"},
      {"inner_value_without_time",
       [](PolicyModel& m) {
         auto& l = m.critics->inner_value->mlp.layers[0];
         l.in = 10, l.weight.resize(static_cast<size_t>(10 * l.out));
       },
       "critics.inner_value.mlp.layers[0].in: expected input width 14, got 10"},
      {"critic_activation_garbage",
       [](PolicyModel& m) { m.critics->value->activation = static_cast<Activation>(9); },
       "critics.value.activation: unknown activation 9"},
  };
  return v;
}

TEST(CheckpointBadInput, EverySemanticViolationIsRejectedWithItsField) {
  const PolicyModel good = small_full_model();
  ASSERT_TRUE(validate(good, nullptr));
  for (const Violation& v : violations()) {
    SCOPED_TRACE(v.name);
    PolicyModel m = good;
    v.apply(m);
    std::string error;
    EXPECT_FALSE(validate(m, &error));
    EXPECT_NE(error.find(v.expect), std::string::npos) << "validate: " << error;
    EXPECT_THROW(serialize(m), std::invalid_argument);

    const std::vector<uint8_t> bytes = detail::serialize_unchecked(m);
    PolicyModel out;
    std::string perror;
    EXPECT_FALSE(parse(bytes.data(), bytes.size(), &out, &perror));
    // The decoder reports an unknown enum itself (kUnsupported) with its own wording.
    if (std::string(v.name) == "critic_activation_garbage")
      EXPECT_NE(perror.find("critics.value.activation: unknown activation 9"), std::string::npos)
          << perror;
    else
      EXPECT_NE(perror.find(v.expect), std::string::npos) << "parse: " << perror;
  }
}

}  // namespace
}  // namespace dia::checkpoint
