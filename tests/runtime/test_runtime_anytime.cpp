// The anytime act (include/dia.h, issue 13 item 4) through the real libdia.so: for every
// way of cutting the K denoising steps into act_step calls (1, 2, 3, 7 and K at a time,
// and a mixed schedule with zero-step calls), begin/step/end gives bit for bit the actions
// and chain of dia_policy_act / dia_policy_act_chain at the same seed and call index, in
// both sampling modes, with and without fine-tuned steps and a final clip. Misuse (order,
// NULL, sizes, NaN) returns the documented status and leaves the session usable: the next
// correct chain still matches plain act.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "dia.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"

namespace {

struct Case {
  const char* name;
  int K, K_ft;
  bool final_clip;
};

std::vector<uint8_t> model_bytes(const Case& c) {
  dia::checkpoint::RandomModelSpec spec;  // Avoid dimensions, narrow MLP
  spec.mlp_dims = {32, 32, 32};
  spec.activation = dia::Activation::kMish;
  spec.denoising_steps = c.K;
  spec.ft_denoising_steps = c.K_ft;
  if (c.final_clip) spec.final_action_clip_value = 0.9f;
  return dia::checkpoint::serialize(dia::checkpoint::make_random_model(spec, 21));
}

std::vector<float> obs_of_call(int call) {
  std::vector<float> o(4);
  for (int i = 0; i < 4; ++i) o[size_t(i)] = 0.3f * float(((7 * i + 3 * call) % 11) - 5) / 5.0f;
  return o;
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(float) * a.size()) == 0;
}

class Anytime : public ::testing::Test {
 protected:
  void load(const Case& c) {
    bytes_ = model_bytes(c);
    ASSERT_EQ(dia_policy_load_buffer(bytes_.data(), bytes_.size(), &policy_), DIA_OK)
        << dia_last_error_message();
    dia_policy_info info;
    info.struct_size = sizeof info;
    ASSERT_EQ(dia_policy_get_info(policy_, &info), DIA_OK);
    K_ = info.denoising_steps;
    A_ = size_t(info.horizon_steps) * size_t(info.action_dim);
    C_ = size_t(info.ft_denoising_steps + 1) * A_;
  }
  dia_session* session(uint64_t seed, bool deterministic) {
    dia_session_params p = dia_session_default_params();
    p.seed = seed;
    p.deterministic = deterministic ? 1 : 0;
    dia_session* s = nullptr;
    EXPECT_EQ(dia_session_create(policy_, &p, &s), DIA_OK) << dia_last_error_message();
    return s;
  }
  // One anytime chain; steps[i] is the budget of the i-th act_step call (cycled).
  void anytime(dia_session* s, const std::vector<float>& obs, const std::vector<int>& steps,
               std::vector<float>* act, std::vector<float>* chain, int* calls) {
    ASSERT_EQ(dia_policy_act_begin(s, obs.data(), obs.size()), DIA_OK) << dia_last_error_message();
    int32_t done = 0;
    int n = 0, run = 0;
    while (!done) {
      const int want = steps[size_t(n) % steps.size()];
      ASSERT_EQ(dia_policy_act_step(s, want, &done), DIA_OK) << dia_last_error_message();
      run += std::min(want, K_ - run);
      ASSERT_EQ(done != 0, run == K_) << "after " << run << " steps";
      ++n;
      ASSERT_LE(n, 10 * K_ + 10);
    }
    act->assign(A_, 0.0f);
    if (chain) chain->assign(C_, 0.0f);
    ASSERT_EQ(
        dia_policy_act_end(s, act->data(), A_, chain ? chain->data() : nullptr, chain ? C_ : 0),
        DIA_OK)
        << dia_last_error_message();
    *calls = n;
  }
  void TearDown() override { dia_policy_free(policy_); }
  std::vector<uint8_t> bytes_;
  dia_policy* policy_ = nullptr;
  int K_ = 0;
  size_t A_ = 0, C_ = 0;
};

TEST_F(Anytime, BitIdenticalToActForEverySplit) {
  const Case cases[] = {
      {"K20_Kft10", 20, 10, false}, {"K7_Kft0_clip", 7, 0, true}, {"K5_Kft5", 5, 5, false}};
  for (const Case& c : cases) {
    load(c);
    for (bool deterministic : {true, false}) {
      std::vector<std::vector<int>> splits = {{1}, {2}, {3}, {7}, {K_}, {0, 1, 4, 0, 2}};
      for (const auto& split : splits) {
        dia_session* ref = session(99, deterministic);
        dia_session* any = session(99, deterministic);
        for (int call = 0; call < 3; ++call) {
          const std::vector<float> obs = obs_of_call(call);
          const bool with_chain = call != 1;
          std::vector<float> a_ref(A_), c_ref(C_), a_any, c_any;
          if (with_chain) {
            ASSERT_EQ(dia_policy_act_chain(ref, obs.data(), 4, a_ref.data(), A_, c_ref.data(), C_),
                      DIA_OK);
          } else {
            ASSERT_EQ(dia_policy_act(ref, obs.data(), 4, a_ref.data(), A_), DIA_OK);
          }
          int calls = 0;
          anytime(any, obs, split, &a_any, with_chain ? &c_any : nullptr, &calls);
          const std::string what = std::string(c.name) + (deterministic ? " det" : " expl") +
                                   " split " + std::to_string(split[0]) + " call " +
                                   std::to_string(call);
          EXPECT_TRUE(same_bits(a_ref, a_any)) << what;
          if (with_chain) {
            EXPECT_TRUE(same_bits(c_ref, c_any)) << what;
          }
          if (split.size() == 1) {
            EXPECT_EQ(calls, (K_ + split[0] - 1) / split[0]) << what;
          }
        }
        // Both streams are at call 3: the next plain act calls agree too.
        std::vector<float> a1(A_), a2(A_);
        const std::vector<float> obs = obs_of_call(3);
        ASSERT_EQ(dia_policy_act(ref, obs.data(), 4, a1.data(), A_), DIA_OK);
        ASSERT_EQ(dia_policy_act(any, obs.data(), 4, a2.data(), A_), DIA_OK);
        EXPECT_TRUE(same_bits(a1, a2)) << c.name;
        dia_session_free(ref);
        dia_session_free(any);
      }
    }
    dia_policy_free(policy_);
    policy_ = nullptr;
  }
}

// The test above can fail: a different call index gives different actions (exploring).
TEST_F(Anytime, DifferentCallIndexGivesDifferentActions) {
  load({"K20", 20, 10, false});
  dia_session* s = session(5, false);
  const std::vector<float> obs = obs_of_call(0);
  std::vector<float> a0, a1;
  int calls = 0;
  anytime(s, obs, {K_}, &a0, nullptr, &calls);
  anytime(s, obs, {K_}, &a1, nullptr, &calls);
  EXPECT_FALSE(same_bits(a0, a1));
  dia_session_free(s);
}

void expect_status(dia_status got, dia_status want) {
  EXPECT_EQ(got, want) << dia_status_string(got) << ": " << dia_last_error_message();
  if (want != DIA_OK) {
    EXPECT_GT(std::strlen(dia_last_error_message()), 0u);
  }
}

TEST_F(Anytime, MisuseReturnsAStatusAndLeavesTheSessionUsable) {
  load({"K20", 20, 10, false});
  dia_session* s = session(7, false);
  dia_session* ref = session(7, false);
  const std::vector<float> obs = obs_of_call(0);
  std::vector<float> act(A_), chain(C_);
  int32_t done = -1;

  // Nothing begun: step and end are out of order; NULLs are NULL errors.
  expect_status(dia_policy_act_step(s, 1, &done), DIA_ERR_CALL_ORDER);
  EXPECT_EQ(done, -1);
  expect_status(dia_policy_act_end(s, act.data(), A_, nullptr, 0), DIA_ERR_CALL_ORDER);
  expect_status(dia_policy_act_begin(nullptr, obs.data(), 4), DIA_ERR_NULL_ARGUMENT);
  expect_status(dia_policy_act_step(nullptr, 1, &done), DIA_ERR_NULL_ARGUMENT);
  expect_status(dia_policy_act_end(nullptr, act.data(), A_, nullptr, 0), DIA_ERR_NULL_ARGUMENT);
  expect_status(dia_policy_act_cancel(nullptr), DIA_ERR_NULL_ARGUMENT);
  expect_status(dia_policy_act_cancel(s), DIA_OK);  // nothing to cancel: fine

  // Bad begin arguments do not start a chain nor take a call index.
  expect_status(dia_policy_act_begin(s, nullptr, 4), DIA_ERR_NULL_ARGUMENT);
  expect_status(dia_policy_act_begin(s, obs.data(), 3), DIA_ERR_SIZE_MISMATCH);
  std::vector<float> nan_obs = obs;
  nan_obs[2] = std::numeric_limits<float>::quiet_NaN();
  expect_status(dia_policy_act_begin(s, nan_obs.data(), 4), DIA_ERR_NON_FINITE);
  expect_status(dia_policy_act_step(s, 1, &done), DIA_ERR_CALL_ORDER);

  // Begin; then begin twice, plain act, end before done, bad step arguments: refused.
  expect_status(dia_policy_act_begin(s, obs.data(), 4), DIA_OK);
  expect_status(dia_policy_act_begin(s, obs_of_call(5).data(), 4), DIA_ERR_CALL_ORDER);
  expect_status(dia_policy_act(s, obs.data(), 4, act.data(), A_), DIA_ERR_CALL_ORDER);
  expect_status(dia_policy_act_batch(s, 1, obs.data(), 4, act.data(), A_, nullptr, 0),
                DIA_ERR_CALL_ORDER);
  expect_status(dia_policy_act_step(s, 3, &done), DIA_OK);
  EXPECT_EQ(done, 0);
  expect_status(dia_policy_act_end(s, act.data(), A_, nullptr, 0), DIA_ERR_CALL_ORDER);
  expect_status(dia_policy_act_step(s, -1, &done), DIA_ERR_INVALID_ARGUMENT);
  expect_status(dia_policy_act_step(s, 1, nullptr), DIA_ERR_NULL_ARGUMENT);
  // A reseed in the middle does not touch the chain (it keeps its seed and call index).
  expect_status(dia_session_reseed(s, 12345), DIA_OK);
  done = 0;
  while (!done) expect_status(dia_policy_act_step(s, 4, &done), DIA_OK);
  expect_status(dia_policy_act_step(s, 4, &done), DIA_OK);  // done already: runs nothing
  EXPECT_EQ(done, 1);
  // Bad end arguments keep the finished chain: the retry succeeds.
  expect_status(dia_policy_act_end(s, nullptr, A_, nullptr, 0), DIA_ERR_NULL_ARGUMENT);
  expect_status(dia_policy_act_end(s, act.data(), A_ - 1, nullptr, 0), DIA_ERR_SIZE_MISMATCH);
  expect_status(dia_policy_act_end(s, act.data(), A_, chain.data(), C_ + 1), DIA_ERR_SIZE_MISMATCH);
  expect_status(dia_policy_act_end(s, act.data(), A_, chain.data(), C_), DIA_OK);
  std::vector<float> a_ref(A_), c_ref(C_);
  ASSERT_EQ(dia_policy_act_chain(ref, obs.data(), 4, a_ref.data(), A_, c_ref.data(), C_), DIA_OK);
  EXPECT_TRUE(same_bits(act, a_ref));
  EXPECT_TRUE(same_bits(chain, c_ref));
  expect_status(dia_policy_act_end(s, act.data(), A_, nullptr, 0), DIA_ERR_CALL_ORDER);  // ended

  // After the reseed the session's stream is at (12345, 0): plain act works again and
  // matches a fresh session with that seed.
  dia_session* fresh = session(12345, false);
  std::vector<float> a1(A_), a2(A_);
  expect_status(dia_policy_act(s, obs.data(), 4, a1.data(), A_), DIA_OK);
  expect_status(dia_policy_act(fresh, obs.data(), 4, a2.data(), A_), DIA_OK);
  EXPECT_TRUE(same_bits(a1, a2));

  // Cancel drops a chain; its call index stays used, as with a plain act.
  expect_status(dia_policy_act_begin(s, obs.data(), 4), DIA_OK);
  expect_status(dia_policy_act_step(s, 2, &done), DIA_OK);
  expect_status(dia_policy_act_cancel(s), DIA_OK);
  expect_status(dia_policy_act_step(s, 1, &done), DIA_ERR_CALL_ORDER);
  expect_status(dia_policy_act(fresh, obs.data(), 4, a2.data(), A_),
                DIA_OK);  // fresh: call 1 burnt
  expect_status(dia_policy_act(s, obs.data(), 4, a1.data(), A_), DIA_OK);
  expect_status(dia_policy_act(fresh, obs.data(), 4, a2.data(), A_), DIA_OK);
  EXPECT_TRUE(same_bits(a1, a2));
  dia_session_free(fresh);
  dia_session_free(ref);
  dia_session_free(s);
}

}  // namespace
