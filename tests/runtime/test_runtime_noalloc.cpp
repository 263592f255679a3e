// The act paths allocate nothing after dia_session_create() (dia.h "Real-time rules").
//
// Counting hooks: operator new/delete (every form) are replaced in this binary, and so are
// malloc/calloc/realloc/free/aligned_alloc/memalign/posix_memalign, forwarding to glibc's
// __libc_* entry points. The ABI is linked statically (dia_c_abi objects) so every
// allocation the runtime could make goes through these hooks. Under AddressSanitizer the
// malloc family belongs to ASan's interceptors, so only the operator new count is kept
// there (the runtime allocates only through operator new).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <new>
#include <vector>

#include "dia.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"

#include "tests/common/alloc_hooks.h"  // the counting hooks, shared with the trainer's test

using alloc_hooks::g_allocs;
using alloc_hooks::g_counting;

namespace {

class NoAlloc : public ::testing::Test {
 protected:
  void SetUp() override {
    dia::checkpoint::RandomModelSpec spec;  // Avoid dimensions, narrow MLP: 10k calls stay fast
    spec.mlp_dims = {32, 32, 32};
    bytes_ = dia::checkpoint::serialize(dia::checkpoint::make_random_model(spec, 8));
    ASSERT_EQ(dia_policy_load_buffer(bytes_.data(), bytes_.size(), &policy_), DIA_OK);
    dia_session_params p = dia_session_default_params();
    p.max_batch = 8;
    p.deterministic = 0;
    ASSERT_EQ(dia_session_create(policy_, &p, &session_), DIA_OK);
    obs_.assign(8 * 4, 0.2f);
    act_.assign(8 * 8, 0);
    chain_.assign(8 * 88, 0);
  }
  void TearDown() override {
    dia_session_free(session_);
    dia_policy_free(policy_);
  }
  template <class F>
  long allocations_over(int calls, F&& f) {
    g_allocs = 0;
    g_counting = true;
    for (int i = 0; i < calls; ++i) f(i);
    g_counting = false;
    return g_allocs.load();
  }
  std::vector<uint8_t> bytes_;
  dia_policy* policy_ = nullptr;
  dia_session* session_ = nullptr;
  std::vector<float> obs_, act_, chain_;
};

// The hooks work: an allocation while counting is seen (guards against a test that can
// never fail because the hooks are not in use).
TEST_F(NoAlloc, HooksSeeAllocations) {
  const long n = allocations_over(1, [](int) {
    std::vector<int>* v = new std::vector<int>(100);
    delete v;
  });
  EXPECT_GE(n, 2);
#if !defined(DIA_TEST_ASAN)
  const long m = allocations_over(1, [](int) { std::free(std::malloc(64)); });
  EXPECT_EQ(m, 1);
#endif
}

TEST_F(NoAlloc, Act) {
  int bad = 0;
  const long n = allocations_over(10000, [&](int) {
    bad += dia_policy_act(session_, obs_.data(), 4, act_.data(), 8) != DIA_OK;
  });
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(n, 0);
}

TEST_F(NoAlloc, ActChain) {
  int bad = 0;
  const long n = allocations_over(10000, [&](int) {
    bad += dia_policy_act_chain(session_, obs_.data(), 4, act_.data(), 8, chain_.data(), 88) != DIA_OK;
  });
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(n, 0);
}

TEST_F(NoAlloc, ActBatchAndReseed) {
  int bad = 0;
  const long n = allocations_over(10000, [&](int i) {
    const size_t b = size_t(1 + i % 8);
    bad += dia_policy_act_batch(session_, b, obs_.data(), b * 4, act_.data(), b * 8,
                                (i & 1) ? chain_.data() : nullptr, (i & 1) ? b * 88 : 0) != DIA_OK;
    if (i % 1000 == 0) bad += dia_session_reseed(session_, uint64_t(i)) != DIA_OK;
  });
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(n, 0);
}

// The batch split (issue 13 item 2): a threads = 2 session's act_batch hands samples to
// its worker and waits for it without allocating, on either thread (the hooks count on
// every thread). Batches of 1 .. 8 (1 runs on the caller alone, the rest are split),
// chain on every other call.
TEST_F(NoAlloc, ActBatchSplitOverTwoThreads) {
  dia_session_params p = dia_session_default_params();
  p.max_batch = 8;
  p.deterministic = 0;
  p.threads = 2;
  dia_session* split = nullptr;
  ASSERT_EQ(dia_session_create(policy_, &p, &split), DIA_OK) << dia_last_error_message();
  int bad = 0;
  const long n = allocations_over(3000, [&](int i) {
    const size_t b = size_t(1 + i % 8);
    bad += dia_policy_act_batch(split, b, obs_.data(), b * 4, act_.data(), b * 8,
                                (i & 1) ? chain_.data() : nullptr, (i & 1) ? b * 88 : 0) != DIA_OK;
  });
  dia_session_free(split);
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(n, 0);
}

// bf16 weights (issue 13 item 3): a DIA_WEIGHTS_BF16 session packs its weights in
// dia_session_create; its act, batch and anytime calls then allocate nothing.
TEST_F(NoAlloc, Bf16SessionActBatchAnytime) {
  dia_session_params p = dia_session_default_params();
  p.max_batch = 8;
  p.deterministic = 0;
  p.weights = DIA_WEIGHTS_BF16;
  dia_session* s = nullptr;
  ASSERT_EQ(dia_session_create(policy_, &p, &s), DIA_OK) << dia_last_error_message();
  int bad = 0;
  const long n = allocations_over(3000, [&](int i) {
    const size_t b = size_t(1 + i % 8);
    bad += dia_policy_act_batch(s, b, obs_.data(), b * 4, act_.data(), b * 8,
                                (i & 1) ? chain_.data() : nullptr, (i & 1) ? b * 88 : 0) != DIA_OK;
    bad += dia_policy_act_begin(s, obs_.data(), 4) != DIA_OK;
    int32_t done = 0;
    while (!done) bad += dia_policy_act_step(s, 3, &done) != DIA_OK;
    bad += dia_policy_act_end(s, act_.data(), 8, nullptr, 0) != DIA_OK;
  });
  dia_session_free(s);
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(n, 0);
}

// The anytime act (issue 13 item 4): begin, steps of 1..3 at a time, end with and without
// the chain, a cancel now and then, all without allocating.
TEST_F(NoAlloc, AnytimeBeginStepEndCancel) {
  int bad = 0, chains = 0;
  const long n = allocations_over(3000, [&](int i) {
    bad += dia_policy_act_begin(session_, obs_.data(), 4) != DIA_OK;
    int32_t done = 0;
    int steps = 0;
    while (!done) {
      bad += dia_policy_act_step(session_, 1 + (i + steps) % 3, &done) != DIA_OK;
      ++steps;
      if (i % 100 == 7 && steps == 2) break;
    }
    if (!done) {
      bad += dia_policy_act_cancel(session_) != DIA_OK;
      return;
    }
    bad += dia_policy_act_end(session_, act_.data(), 8, (i & 1) ? chain_.data() : nullptr, (i & 1) ? 88 : 0) !=
           DIA_OK;
    ++chains;
  });
  EXPECT_EQ(bad, 0);
  EXPECT_GT(chains, 2900);
  EXPECT_EQ(n, 0);
}

}  // namespace

#if !defined(DIA_TEST_ASAN)
int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
#else
int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  std::printf("AddressSanitizer build: malloc-family hooks disabled, counting operator new only\n");
  return RUN_ALL_TESTS();
}
#endif
