// The batch split (issue 13 item 2): dia_session_params.threads > 1 splits
// dia_policy_act_batch's samples over worker threads started at session creation. Tested
// here: bit-identical actions and chains to threads = 1 for every batch size (1, smaller
// than the thread count, odd) in both sampling modes and across consecutive calls (the
// stream advances the same way); the C++ act_batch_normalized split; the single-sample and
// anytime calls of a threaded session; the 0.2-sized params struct; bad thread counts;
// the workers are really started and joined (/proc/self/task); create/free in a loop.
// The allocation-free part is in test_runtime_noalloc.cpp (it owns the counting hooks).
// The ABI is linked statically (dia_c_abi objects) so the C++ Session is reachable too.
#include <dirent.h>
#include <gtest/gtest.h>

#include <climits>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "dia.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "runtime/policy.h"

namespace {

// Two shapes: Avoid-like residual ReLU with a fine-tuned half (chain of K_ft + 1 entries),
// and a plain Mish MLP with To = 2, K_ft = 0 and a final clip (the other chain and finish
// paths). Widths that are not multiples of the kernels' panel exercise the tile edges.
dia::checkpoint::RandomModelSpec spec_of(int which) {
  dia::checkpoint::RandomModelSpec s;
  if (which == 0) {
    s.mlp_dims = {40, 40, 40};
    s.denoising_steps = 12;
    s.ft_denoising_steps = 6;
  } else {
    s.obs_dim = 5;
    s.action_dim = 3;
    s.cond_steps = 2;
    s.horizon_steps = 3;
    s.act_steps = 2;
    s.mlp_dims = {24, 56};
    s.residual_style = false;
    s.activation = dia::Activation::kMish;
    s.denoising_steps = 10;
    s.ft_denoising_steps = 0;
    s.final_action_clip_value = 0.8f;
  }
  s.task_name = "batch-threads-test";
  return s;
}

struct Dims {
  size_t obs, act, chain;
};

class BatchThreads : public ::testing::TestWithParam<int> {
 protected:
  void SetUp() override {
    bytes_ =
        dia::checkpoint::serialize(dia::checkpoint::make_random_model(spec_of(GetParam()), 31));
    ASSERT_EQ(dia_policy_load_buffer(bytes_.data(), bytes_.size(), &policy_), DIA_OK)
        << dia_last_error_message();
    dia_policy_info info;
    std::memset(&info, 0, sizeof info);
    info.struct_size = sizeof info;
    ASSERT_EQ(dia_policy_get_info(policy_, &info), DIA_OK);
    d_.obs = size_t(info.cond_steps * info.obs_dim);
    d_.act = size_t(info.horizon_steps * info.action_dim);
    d_.chain = size_t(info.ft_denoising_steps + 1) * d_.act;
    obs_.resize(kMaxBatch * d_.obs);
    // Distinct observations per sample (a mixed-up split would show), some beyond the
    // normalisation range so the obs clip is exercised.
    for (size_t i = 0; i < obs_.size(); ++i) obs_[i] = float(int(i * 37 % 29) - 14) / 9.0f;
  }
  void TearDown() override { dia_policy_free(policy_); }

  dia_session* make(int threads, int deterministic, int max_batch = kMaxBatch,
                    uint64_t seed = 1234) {
    dia_session_params p = dia_session_default_params();
    p.seed = seed;
    p.deterministic = deterministic;
    p.max_batch = max_batch;
    p.threads = threads;
    dia_session* s = nullptr;
    EXPECT_EQ(dia_session_create(policy_, &p, &s), DIA_OK) << dia_last_error_message();
    return s;
  }

  // Consecutive batches of the sizes below (1, smaller than 2 and 3 threads, odd, full),
  // the chain on every other call; all outputs appended in order.
  std::vector<float> run_sequence(dia_session* s) {
    static const size_t kSizes[] = {7, 1, 2, 5, 3, 6, 7, 4};
    std::vector<float> out;
    int call = 0;
    for (size_t n : kSizes) {
      std::vector<float> act(n * d_.act, -99.0f), chain(n * d_.chain, -99.0f);
      const bool with_chain = call++ % 2 == 0;
      EXPECT_EQ(
          dia_policy_act_batch(s, n, obs_.data(), n * d_.obs, act.data(), act.size(),
                               with_chain ? chain.data() : nullptr, with_chain ? chain.size() : 0),
          DIA_OK)
          << dia_last_error_message();
      out.insert(out.end(), act.begin(), act.end());
      if (with_chain) out.insert(out.end(), chain.begin(), chain.end());
    }
    return out;
  }

  static constexpr size_t kMaxBatch = 7;
  std::vector<uint8_t> bytes_;
  dia_policy* policy_ = nullptr;
  Dims d_{};
  std::vector<float> obs_;
};

void expect_same_bits(const std::vector<float>& a, const std::vector<float>& b,
                      const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  size_t first = a.size();
  for (size_t i = 0; i < a.size() && first == a.size(); ++i)
    if (std::memcmp(&a[i], &b[i], sizeof(float)) != 0) first = i;
  EXPECT_EQ(first, a.size()) << what << ": first differing float " << first << " of " << a.size();
}

// Threads of this process (the gtest runner has no helper threads of its own).
int thread_count() {
  DIR* d = opendir("/proc/self/task");
  if (!d) return -1;
  int n = 0;
  while (dirent* e = readdir(d))
    if (e->d_name[0] != '.') ++n;
  closedir(d);
  return n;
}

TEST_P(BatchThreads, BitIdenticalToOneThreadInBothModes) {
  for (int det = 0; det <= 1; ++det) {
    dia_session* one = make(1, det);
    ASSERT_NE(one, nullptr);
    const std::vector<float> ref = run_sequence(one);
    // The stream of the threads = 1 session must not be a constant (a split that ignored
    // the per-sample call index would then pass): two samples of one batch differ.
    ASSERT_NE(std::memcmp(ref.data(), ref.data() + d_.act, d_.act * sizeof(float)), 0);
    dia_session_free(one);
    // 2 and 3 threads, and 9 > max_batch (only 7 can work).
    for (int threads : {2, 3, 9}) {
      dia_session* s = make(threads, det);
      ASSERT_NE(s, nullptr);
      expect_same_bits(
          run_sequence(s), ref,
          "threads " + std::to_string(threads) + (det ? " deterministic" : " exploring"));
      dia_session_free(s);
    }
  }
}

// A split batch equals n single calls (the documented batch rule holds with threads too),
// and after a reseed the split session repeats itself.
TEST_P(BatchThreads, SplitBatchEqualsSequentialCallsAndReseedRepeats) {
  dia_session* seq = make(1, 0, 1, 99);
  dia_session* split = make(3, 0, kMaxBatch, 99);
  ASSERT_TRUE(seq && split);
  const size_t n = 5;
  std::vector<float> a(n * d_.act), c(n * d_.chain), b(n * d_.act), bc(n * d_.chain);
  for (size_t j = 0; j < n; ++j)
    ASSERT_EQ(dia_policy_act_chain(seq, obs_.data() + j * d_.obs, d_.obs, a.data() + j * d_.act,
                                   d_.act, c.data() + j * d_.chain, d_.chain),
              DIA_OK);
  ASSERT_EQ(dia_policy_act_batch(split, n, obs_.data(), n * d_.obs, b.data(), b.size(), bc.data(),
                                 bc.size()),
            DIA_OK);
  expect_same_bits(b, a, "actions");
  expect_same_bits(bc, c, "chain");
  ASSERT_EQ(dia_session_reseed(split, 99), DIA_OK);
  std::vector<float> again(n * d_.act);
  ASSERT_EQ(dia_policy_act_batch(split, n, obs_.data(), n * d_.obs, again.data(), again.size(),
                                 nullptr, 0),
            DIA_OK);
  expect_same_bits(again, a, "after reseed");
  dia_session_free(seq);
  dia_session_free(split);
}

// act, act_chain and the anytime calls of a threaded session run on the caller, on the
// same stream as a threads = 1 session.
TEST_P(BatchThreads, SingleAndAnytimeCallsOfAThreadedSession) {
  dia_session* one = make(1, 0);
  dia_session* two = make(2, 0);
  ASSERT_TRUE(one && two);
  std::vector<float> a1(d_.act), a2(d_.act), c1(d_.chain), c2(d_.chain);
  ASSERT_EQ(dia_policy_act(one, obs_.data(), d_.obs, a1.data(), d_.act), DIA_OK);
  ASSERT_EQ(dia_policy_act(two, obs_.data(), d_.obs, a2.data(), d_.act), DIA_OK);
  expect_same_bits(a2, a1, "act");
  ASSERT_EQ(dia_policy_act_chain(one, obs_.data(), d_.obs, a1.data(), d_.act, c1.data(), d_.chain),
            DIA_OK);
  ASSERT_EQ(dia_policy_act_begin(two, obs_.data(), d_.obs), DIA_OK);
  // A batch while the anytime chain runs is refused as with threads = 1.
  std::vector<float> b(2 * d_.act);
  EXPECT_EQ(dia_policy_act_batch(two, 2, obs_.data(), 2 * d_.obs, b.data(), b.size(), nullptr, 0),
            DIA_ERR_CALL_ORDER);
  int32_t done = 0;
  while (!done) ASSERT_EQ(dia_policy_act_step(two, 3, &done), DIA_OK);
  ASSERT_EQ(dia_policy_act_end(two, a2.data(), d_.act, c2.data(), d_.chain), DIA_OK);
  expect_same_bits(a2, a1, "anytime actions");
  expect_same_bits(c2, c1, "anytime chain");
  // And a split batch afterwards continues the same stream.
  std::vector<float> b1(4 * d_.act), b2(4 * d_.act);
  ASSERT_EQ(dia_policy_act_batch(one, 4, obs_.data(), 4 * d_.obs, b1.data(), b1.size(), nullptr, 0),
            DIA_OK);
  ASSERT_EQ(dia_policy_act_batch(two, 4, obs_.data(), 4 * d_.obs, b2.data(), b2.size(), nullptr, 0),
            DIA_OK);
  expect_same_bits(b2, b1, "batch after anytime");
  dia_session_free(one);
  dia_session_free(two);
}

// The C++ API the trainer uses: act_batch_normalized splits too, bit-identically.
TEST_P(BatchThreads, NormalizedBatchSplitMatchesOneThread) {
  std::string err;
  dia::PolicyModel m = dia::checkpoint::make_random_model(spec_of(GetParam()), 31);
  std::unique_ptr<dia::Policy> p = dia::Policy::create(std::move(m), &err);
  ASSERT_TRUE(p) << err;
  dia::SessionOptions o;
  o.seed = 5;
  o.deterministic = false;
  o.max_batch = int(kMaxBatch);
  dia::Session one(*p, o);
  o.threads = 3;
  dia::Session three(*p, o);
  EXPECT_EQ(three.options().threads, 3);
  std::vector<float> obs_n(kMaxBatch * d_.obs);
  for (size_t i = 0; i < obs_n.size(); ++i) obs_n[i] = float(int(i % 13) - 6) / 7.0f;
  for (size_t n : {size_t(7), size_t(2), size_t(5)}) {
    std::vector<float> a(n * d_.act), b(n * d_.act), ca(n * d_.chain), cb(n * d_.chain);
    ASSERT_EQ(one.act_batch_normalized(n, obs_n.data(), a.data(), ca.data()), dia::Status::kOk);
    ASSERT_EQ(three.act_batch_normalized(n, obs_n.data(), b.data(), cb.data()), dia::Status::kOk);
    expect_same_bits(b, a, "normalized actions n=" + std::to_string(n));
    expect_same_bits(cb, ca, "normalized chain n=" + std::to_string(n));
    EXPECT_EQ(three.counter(), one.counter());
  }
  o.threads = 0;
  EXPECT_THROW((dia::Session{*p, o}), std::invalid_argument);
  o.threads = dia::kMaxSessionThreads + 1;
  EXPECT_THROW((dia::Session{*p, o}), std::invalid_argument);
}

// The workers exist while the session lives and are joined by dia_session_free.
TEST_P(BatchThreads, WorkersStartedAtCreateAndJoinedAtFree) {
  const int before = thread_count();
  ASSERT_GT(before, 0);
  dia_session* s = make(3, 1);
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(thread_count(), before + 2);
  dia_session* capped = make(8, 1, 2);  // min(threads, max_batch) - 1 = 1 worker
  ASSERT_NE(capped, nullptr);
  EXPECT_EQ(thread_count(), before + 3);
  dia_session_free(capped);
  EXPECT_EQ(thread_count(), before + 2);
  dia_session_free(s);
  EXPECT_EQ(thread_count(), before);
  dia_session* single = make(1, 1);
  EXPECT_EQ(thread_count(), before);
  dia_session_free(single);
}

// Create/free in a loop, with and without a call in between (a free right after create
// races the workers' start): no hang (ctest timeout), no leak (LSan in the sanitizer tree).
TEST_P(BatchThreads, CreateFreeLoop) {
  const int before = thread_count();
  std::vector<float> a(kMaxBatch * d_.act);
  for (int i = 0; i < 60; ++i) {
    dia_session* s = make(2 + i % 3, i % 2);
    ASSERT_NE(s, nullptr);
    if (i % 3 != 0) {
      const size_t n = size_t(1 + i % int(kMaxBatch));
      ASSERT_EQ(
          dia_policy_act_batch(s, n, obs_.data(), n * d_.obs, a.data(), n * d_.act, nullptr, 0),
          DIA_OK);
    }
    dia_session_free(s);
  }
  EXPECT_EQ(thread_count(), before);
}

INSTANTIATE_TEST_SUITE_P(Shapes, BatchThreads, ::testing::Values(0, 1),
                         [](const ::testing::TestParamInfo<int>& i) {
                           return i.param == 0 ? std::string("residual_relu_ft")
                                               : std::string("plain_mish_clip");
                         });

// ---- params ---------------------------------------------------------------------------

class BatchThreadsParams : public ::testing::Test {
 protected:
  void SetUp() override {
    dia::checkpoint::RandomModelSpec s;
    s.mlp_dims = {16, 16, 16};
    bytes_ = dia::checkpoint::serialize(dia::checkpoint::make_random_model(s, 3));
    ASSERT_EQ(dia_policy_load_buffer(bytes_.data(), bytes_.size(), &policy_), DIA_OK);
  }
  void TearDown() override { dia_policy_free(policy_); }
  std::vector<uint8_t> bytes_;
  dia_policy* policy_ = nullptr;
};

TEST_F(BatchThreadsParams, DefaultsAndVersion) {
  const dia_session_params p = dia_session_default_params();
  EXPECT_EQ(p.struct_size, sizeof p);
  EXPECT_EQ(p.threads, 1);
  EXPECT_EQ(DIA_VERSION_MINOR, 4);
  EXPECT_GE(dia_version(), uint32_t(DIA_VERSION_ENCODE(0, 4, 0)));
  EXPECT_EQ(DIA_MAX_SESSION_THREADS, dia::kMaxSessionThreads);
}

// A program built against dia.h 0.2 passes a struct that ends after max_batch: it is read
// up to its size only (the heap block below ends there, so ASan would see an over-read)
// and acts as threads = 1.
TEST_F(BatchThreadsParams, OldSizeStructStillWorks) {
  const size_t old_size = offsetof(dia_session_params, threads);
  ASSERT_LT(old_size, sizeof(dia_session_params));
  auto* old = static_cast<dia_session_params*>(std::malloc(old_size));
  ASSERT_NE(old, nullptr);
  old->struct_size = old_size;
  old->seed = 8;
  old->deterministic = 0;
  old->max_batch = 3;
  dia_session* s = nullptr;
  ASSERT_EQ(dia_session_create(policy_, old, &s), DIA_OK) << dia_last_error_message();
  std::free(old);
  dia_session_params cur = dia_session_default_params();
  cur.seed = 8;
  cur.deterministic = 0;
  cur.max_batch = 3;
  dia_session* ref = nullptr;
  ASSERT_EQ(dia_session_create(policy_, &cur, &ref), DIA_OK);
  std::vector<float> obs(3 * 4, 0.25f), a(3 * 8), b(3 * 8);
  ASSERT_EQ(dia_policy_act_batch(s, 3, obs.data(), 12, a.data(), 24, nullptr, 0), DIA_OK);
  ASSERT_EQ(dia_policy_act_batch(ref, 3, obs.data(), 12, b.data(), 24, nullptr, 0), DIA_OK);
  expect_same_bits(a, b, "0.2-sized params");
  dia_session_free(s);
  dia_session_free(ref);
  // Sizes between the two layouts are neither: refused.
  cur.struct_size = old_size + 4;
  s = reinterpret_cast<dia_session*>(0x1);
  EXPECT_EQ(dia_session_create(policy_, &cur, &s), DIA_ERR_SIZE_MISMATCH);
  EXPECT_EQ(s, nullptr);
  cur.struct_size = old_size - 4;
  EXPECT_EQ(dia_session_create(policy_, &cur, &s), DIA_ERR_SIZE_MISMATCH);
}

// threads = 0 is the zero-filled (extension rule) value and means 1.
TEST_F(BatchThreadsParams, ZeroThreadsMeansOne) {
  const int before = thread_count();
  dia_session_params p = dia_session_default_params();
  p.max_batch = 4;
  p.threads = 0;
  dia_session* s = nullptr;
  ASSERT_EQ(dia_session_create(policy_, &p, &s), DIA_OK) << dia_last_error_message();
  EXPECT_EQ(thread_count(), before);
  std::vector<float> obs(4 * 4, 0.5f), a(4 * 8);
  EXPECT_EQ(dia_policy_act_batch(s, 4, obs.data(), 16, a.data(), 32, nullptr, 0), DIA_OK);
  dia_session_free(s);
}

TEST_F(BatchThreadsParams, BadThreadCountsAreInvalidArgument) {
  for (int32_t bad : {-1, -256, INT32_MIN, DIA_MAX_SESSION_THREADS + 1, 100000, INT32_MAX}) {
    dia_session_params p = dia_session_default_params();
    p.max_batch = 4;
    p.threads = bad;
    dia_session* s = reinterpret_cast<dia_session*>(0x1);
    EXPECT_EQ(dia_session_create(policy_, &p, &s), DIA_ERR_INVALID_ARGUMENT) << bad;
    EXPECT_EQ(s, nullptr);
    EXPECT_NE(std::strstr(dia_last_error_message(), "threads"), nullptr)
        << dia_last_error_message();
  }
  // The cap itself is valid (with max_batch 1 it starts no worker).
  dia_session_params p = dia_session_default_params();
  p.threads = DIA_MAX_SESSION_THREADS;
  dia_session* s = nullptr;
  EXPECT_EQ(dia_session_create(policy_, &p, &s), DIA_OK) << dia_last_error_message();
  dia_session_free(s);
}

}  // namespace
