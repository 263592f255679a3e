// The C ABI (include/dia.h, included from C++ here) through the real libdia.so: every bad
// input gives the documented status and a non-empty message, never a crash, and the
// session's stream is unchanged by a rejected call.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "dia.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "dia_checkpoint_generated.h"

namespace {

std::vector<uint8_t> checkpoint_bytes(int K = 20, int K_ft = 10) {
  dia::checkpoint::RandomModelSpec spec;
  spec.mlp_dims = {32, 32, 32};
  spec.denoising_steps = K;
  spec.ft_denoising_steps = K_ft;
  spec.task_name = "c-abi-test";
  return dia::checkpoint::serialize(dia::checkpoint::make_random_model(spec, 5));
}

void expect_error(dia_status got, dia_status want) {
  EXPECT_EQ(got, want) << dia_status_string(got) << ": " << dia_last_error_message();
  EXPECT_GT(std::strlen(dia_last_error_message()), 0u);
}

class CAbi : public ::testing::Test {
 protected:
  void SetUp() override {
    bytes_ = checkpoint_bytes();
    ASSERT_EQ(dia_policy_load_buffer(bytes_.data(), bytes_.size(), &policy_), DIA_OK) << dia_last_error_message();
    dia_session_params p = dia_session_default_params();
    p.max_batch = 4;
    p.deterministic = 0;
    p.seed = 77;
    ASSERT_EQ(dia_session_create(policy_, &p, &session_), DIA_OK) << dia_last_error_message();
    obs_.assign(4 * 4, 0.1f);
    act_.assign(4 * 8, 0.0f);
    chain_.assign(4 * 11 * 8, 0.0f);
  }
  void TearDown() override {
    dia_session_free(session_);
    dia_policy_free(policy_);
  }
  std::vector<uint8_t> bytes_;
  dia_policy* policy_ = nullptr;
  dia_session* session_ = nullptr;
  std::vector<float> obs_, act_, chain_;
};

TEST(CAbiBasics, VersionAndStatusStrings) {
  EXPECT_EQ(dia_version(), uint32_t(DIA_VERSION));
  char buf[32];
  std::snprintf(buf, sizeof buf, "%d.%d.%d", DIA_VERSION_MAJOR, DIA_VERSION_MINOR, DIA_VERSION_PATCH);
  EXPECT_STREQ(dia_version_string(), buf);
  EXPECT_STREQ(dia_status_string(DIA_OK), "DIA_OK");
  EXPECT_STREQ(dia_status_string(DIA_ERR_NON_FINITE), "DIA_ERR_NON_FINITE");
  EXPECT_NE(dia_status_string(static_cast<dia_status>(1234)), nullptr);
  EXPECT_NE(dia_last_error_message(), nullptr);
}

TEST(CAbiBasics, LoadErrors) {
  dia_policy* p = reinterpret_cast<dia_policy*>(0x1);
  expect_error(dia_policy_load_file("/nonexistent/dir/policy.dia", &p), DIA_ERR_IO);
  EXPECT_EQ(p, nullptr);
  EXPECT_NE(std::string(dia_last_error_message()).find("/nonexistent/dir/policy.dia"), std::string::npos);
  expect_error(dia_policy_load_file(nullptr, &p), DIA_ERR_NULL_ARGUMENT);
  expect_error(dia_policy_load_file("/tmp/x.dia", nullptr), DIA_ERR_NULL_ARGUMENT);
  expect_error(dia_policy_load_buffer(nullptr, 10, &p), DIA_ERR_NULL_ARGUMENT);
  expect_error(dia_policy_load_buffer(nullptr, 0, &p), DIA_ERR_BAD_CHECKPOINT);
  const char junk[] = "this is not a checkpoint at all, not even close";
  expect_error(dia_policy_load_buffer(junk, sizeof junk, &p), DIA_ERR_BAD_CHECKPOINT);
  auto bytes = checkpoint_bytes();
  expect_error(dia_policy_load_buffer(bytes.data(), bytes.size() / 2, &p), DIA_ERR_BAD_CHECKPOINT);
  EXPECT_EQ(p, nullptr);
  // A directory exists but is not a readable checkpoint.
  const dia_status st = dia_policy_load_file("/tmp", &p);
  EXPECT_TRUE(st == DIA_ERR_IO || st == DIA_ERR_BAD_CHECKPOINT) << dia_status_string(st);
  dia_policy_free(nullptr);
  dia_session_free(nullptr);
}

// A file from a newer schema is DIA_ERR_UNSUPPORTED, not "bad": the controller should
// upgrade dia rather than distrust the file.
TEST(CAbiBasics, NewerSchemaIsUnsupported) {
  auto bytes = checkpoint_bytes();
  std::vector<uint8_t> buf(bytes.size() + 64);
  uint8_t* data = buf.data() + (64 - reinterpret_cast<uintptr_t>(buf.data()) % 64) % 64;  // flatbuffers alignment
  std::memcpy(data, bytes.data(), bytes.size());
  auto* root = flatbuffers::GetMutableRoot<flatbuffers::Table>(data);
  ASSERT_TRUE(root->SetField<uint32_t>(dia_fb::Checkpoint::VT_SCHEMA_VERSION,
                                       dia::checkpoint::kSchemaVersion + 1, 0));
  ASSERT_TRUE(dia::checkpoint::detail::reseal(data, bytes.size()));  // fresh CRC
  dia_policy* p = reinterpret_cast<dia_policy*>(0x1);
  expect_error(dia_policy_load_buffer(data, bytes.size(), &p), DIA_ERR_UNSUPPORTED);
  EXPECT_EQ(p, nullptr);
  EXPECT_NE(std::string(dia_last_error_message()).find("schema_version"), std::string::npos);
}

TEST(CAbiBasics, LoadFileRoundTrip) {
  const std::string path = ::testing::TempDir() + "/dia_c_abi_roundtrip.dia";
  dia::checkpoint::RandomModelSpec spec;
  spec.mlp_dims = {16, 16, 16};
  dia::checkpoint::write_file_atomic(path, dia::checkpoint::make_random_model(spec, 1));
  dia_policy* p = nullptr;
  ASSERT_EQ(dia_policy_load_file(path.c_str(), &p), DIA_OK) << dia_last_error_message();
  dia_policy_info info;
  info.struct_size = sizeof info;
  ASSERT_EQ(dia_policy_get_info(p, &info), DIA_OK);
  EXPECT_EQ(info.obs_dim, 4);
  EXPECT_EQ(info.denoising_steps, 20);
  dia_policy_free(p);
  std::remove(path.c_str());
}

TEST_F(CAbi, InfoQuery) {
  dia_policy_info info;
  std::memset(&info, 0xab, sizeof info);
  info.struct_size = sizeof info;
  ASSERT_EQ(dia_policy_get_info(policy_, &info), DIA_OK);
  EXPECT_EQ(info.struct_size, sizeof info);
  EXPECT_GE(info.schema_version, 1u);
  EXPECT_EQ(info.obs_dim, 4);
  EXPECT_EQ(info.action_dim, 2);
  EXPECT_EQ(info.horizon_steps, 4);
  EXPECT_EQ(info.act_steps, 4);
  EXPECT_EQ(info.cond_steps, 1);
  EXPECT_EQ(info.denoising_steps, 20);
  EXPECT_EQ(info.ft_denoising_steps, 10);
  EXPECT_STREQ(info.task_name, "c-abi-test");
  ASSERT_NE(info.creator, nullptr);
  // An older, smaller struct is filled up to its size only.
  struct {
    dia_policy_info info;
    char canary[8];
  } small;
  std::memset(&small, 0x5a, sizeof small);
  small.info.struct_size = offsetof(dia_policy_info, action_dim);
  ASSERT_EQ(dia_policy_get_info(policy_, &small.info), DIA_OK);
  EXPECT_EQ(small.info.obs_dim, 4);
  int32_t untouched;
  std::memset(&untouched, 0x5a, sizeof untouched);
  EXPECT_EQ(small.info.action_dim, untouched);
  info.struct_size = sizeof info + 8;
  expect_error(dia_policy_get_info(policy_, &info), DIA_ERR_SIZE_MISMATCH);
  info.struct_size = 0;
  expect_error(dia_policy_get_info(policy_, &info), DIA_ERR_SIZE_MISMATCH);
  expect_error(dia_policy_get_info(nullptr, &info), DIA_ERR_NULL_ARGUMENT);
  expect_error(dia_policy_get_info(policy_, nullptr), DIA_ERR_NULL_ARGUMENT);
}

TEST_F(CAbi, SessionCreateErrors) {
  dia_session* s = reinterpret_cast<dia_session*>(0x1);
  dia_session_params p = dia_session_default_params();
  EXPECT_EQ(p.struct_size, sizeof p);
  EXPECT_EQ(p.seed, 0u);
  EXPECT_EQ(p.deterministic, 1);
  EXPECT_EQ(p.max_batch, 1);
  expect_error(dia_session_create(nullptr, &p, &s), DIA_ERR_NULL_ARGUMENT);
  expect_error(dia_session_create(policy_, nullptr, &s), DIA_ERR_NULL_ARGUMENT);
  expect_error(dia_session_create(policy_, &p, nullptr), DIA_ERR_NULL_ARGUMENT);
  p.struct_size = sizeof p - 4;
  expect_error(dia_session_create(policy_, &p, &s), DIA_ERR_SIZE_MISMATCH);
  EXPECT_EQ(s, nullptr);
  p = dia_session_default_params();
  p.max_batch = 0;
  expect_error(dia_session_create(policy_, &p, &s), DIA_ERR_INVALID_ARGUMENT);
  p.max_batch = -5;
  expect_error(dia_session_create(policy_, &p, &s), DIA_ERR_INVALID_ARGUMENT);
  p.max_batch = 1 << 30;
  expect_error(dia_session_create(policy_, &p, &s), DIA_ERR_INVALID_ARGUMENT);
  expect_error(dia_session_reseed(nullptr, 1), DIA_ERR_NULL_ARGUMENT);
}

TEST_F(CAbi, ActBadInputs) {
  float* o = obs_.data();
  float* a = act_.data();
  float* c = chain_.data();
  expect_error(dia_policy_act(nullptr, o, 4, a, 8), DIA_ERR_NULL_ARGUMENT);
  expect_error(dia_policy_act(session_, nullptr, 4, a, 8), DIA_ERR_NULL_ARGUMENT);
  expect_error(dia_policy_act(session_, o, 4, nullptr, 8), DIA_ERR_NULL_ARGUMENT);
  expect_error(dia_policy_act(session_, o, 3, a, 8), DIA_ERR_SIZE_MISMATCH);
  expect_error(dia_policy_act(session_, o, 5, a, 8), DIA_ERR_SIZE_MISMATCH);
  expect_error(dia_policy_act(session_, o, 4, a, 7), DIA_ERR_SIZE_MISMATCH);
  expect_error(dia_policy_act_chain(session_, o, 4, a, 8, nullptr, 88), DIA_ERR_NULL_ARGUMENT);
  expect_error(dia_policy_act_chain(session_, o, 4, a, 8, c, 87), DIA_ERR_SIZE_MISMATCH);
  expect_error(dia_policy_act_batch(session_, 0, o, 0, a, 0, nullptr, 0), DIA_ERR_INVALID_ARGUMENT);
  expect_error(dia_policy_act_batch(session_, 5, o, 20, a, 40, nullptr, 0), DIA_ERR_INVALID_ARGUMENT);
  expect_error(dia_policy_act_batch(session_, 2, o, 4, a, 16, nullptr, 0), DIA_ERR_SIZE_MISMATCH);
  expect_error(dia_policy_act_batch(session_, 2, o, 8, a, 8, nullptr, 0), DIA_ERR_SIZE_MISMATCH);
  expect_error(dia_policy_act_batch(session_, 2, o, 8, a, 16, c, 88), DIA_ERR_SIZE_MISMATCH);
  expect_error(dia_policy_act_batch(session_, size_t(-1), o, 8, a, 16, nullptr, 0), DIA_ERR_INVALID_ARGUMENT);
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                    -std::numeric_limits<float>::infinity()}) {
    obs_[2] = bad;
    expect_error(dia_policy_act(session_, o, 4, a, 8), DIA_ERR_NON_FINITE);
    expect_error(dia_policy_act_chain(session_, o, 4, a, 8, c, 88), DIA_ERR_NON_FINITE);
    obs_[2] = 0.1f;
    obs_[4 + 3] = bad;  // second sample of a batch
    expect_error(dia_policy_act_batch(session_, 2, o, 8, a, 16, nullptr, 0), DIA_ERR_NON_FINITE);
    obs_[4 + 3] = 0.1f;
  }
  // None of the rejected calls consumed noise: the next call equals a fresh session's first.
  std::vector<float> fresh(8);
  dia_session_params p = dia_session_default_params();
  p.deterministic = 0;
  p.seed = 77;
  dia_session* s2 = nullptr;
  ASSERT_EQ(dia_session_create(policy_, &p, &s2), DIA_OK);
  ASSERT_EQ(dia_policy_act(s2, o, 4, fresh.data(), 8), DIA_OK);
  ASSERT_EQ(dia_policy_act(session_, o, 4, a, 8), DIA_OK);
  EXPECT_EQ(0, std::memcmp(fresh.data(), a, 8 * sizeof(float)));
  dia_session_free(s2);
}

TEST_F(CAbi, ActVariantsAgree) {
  float* o = obs_.data();
  for (size_t j = 0; j < 16; ++j) obs_[j] = 0.05f * float(j) - 0.3f;
  std::vector<float> a1(8), a2(8), ab(32), cb(4 * 88), c1(88);
  // Sequential: act, act_chain, act, act; batch of 4 with chains: the same noise calls.
  ASSERT_EQ(dia_policy_act(session_, o, 4, a1.data(), 8), DIA_OK);
  ASSERT_EQ(dia_policy_act_chain(session_, o + 4, 4, a2.data(), 8, c1.data(), 88), DIA_OK);
  ASSERT_EQ(dia_session_reseed(session_, 77), DIA_OK);
  ASSERT_EQ(dia_policy_act_batch(session_, 4, o, 16, ab.data(), 32, cb.data(), 4 * 88), DIA_OK);
  EXPECT_EQ(0, std::memcmp(a1.data(), ab.data(), 8 * sizeof(float)));
  EXPECT_EQ(0, std::memcmp(a2.data(), ab.data() + 8, 8 * sizeof(float)));
  EXPECT_EQ(0, std::memcmp(c1.data(), cb.data() + 88, 88 * sizeof(float)));
  // The chain's last entry is the normalised action (no final clip in this model): its
  // un-normalisation with [-1, 1] ranges is the identity.
  for (int e = 0; e < 8; ++e) EXPECT_FLOAT_EQ(c1[80 + size_t(e)], a2[size_t(e)]);
  for (float v : ab) EXPECT_TRUE(std::isfinite(v));
}

}  // namespace
