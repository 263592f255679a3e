// Determinism of the sampler (dia.h "Determinism", docs/RNG.md): the same seed gives
// bit-identical chunks across sessions and threads, a batch of n equals n sequential
// calls, and the counter saves/resumes the stream exactly.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <limits>
#include <thread>
#include <vector>

#include "runtime/checkpoint/random_model.h"
#include "runtime/isa.h"
#include "runtime/kernels.h"
#include "runtime/policy.h"
#include "runtime/rng.h"

namespace {

std::unique_ptr<dia::Policy> make_policy(dia::checkpoint::RandomModelSpec spec, uint64_t seed) {
  std::string err;
  auto p = dia::Policy::create(dia::checkpoint::make_random_model(spec, seed), &err);
  EXPECT_TRUE(p) << err;
  return p;
}

dia::checkpoint::RandomModelSpec small_avoid() {
  dia::checkpoint::RandomModelSpec s;  // Avoid dims, narrower MLP to keep the suite fast
  s.mlp_dims = {64, 64, 64};
  return s;
}

std::vector<float> obs_for(const dia::Policy& p, uint64_t i) {
  dia::PhiloxStream r(99, uint32_t(i));
  std::vector<float> o(static_cast<size_t>(p.obs_size()));
  for (float& v : o) v = float(2 * r.uniform() - 1);
  return o;
}

bool bits_equal(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

TEST(Determinism, SameSeedSameBitsAcrossSessions) {
  auto p = make_policy(small_avoid(), 1);
  for (bool det : {true, false}) {
    dia::Session a(*p, {42, det, 1}), b(*p, {42, det, 1}), c(*p, {43, det, 1});
    const auto obs = obs_for(*p, 0);
    std::vector<float> xa(static_cast<size_t>(p->action_size())), xb(xa.size()), xc(xa.size());
    for (int i = 0; i < 20; ++i) {
      ASSERT_EQ(a.act(obs.data(), xa.data()), dia::Status::kOk);
      ASSERT_EQ(b.act(obs.data(), xb.data()), dia::Status::kOk);
      ASSERT_EQ(c.act(obs.data(), xc.data()), dia::Status::kOk);
      EXPECT_TRUE(bits_equal(xa, xb));
      EXPECT_FALSE(bits_equal(xa, xc));  // a different seed gives different noise
    }
  }
}

TEST(Determinism, EightThreadsEqualSingleThreadReference) {
  auto p = make_policy(small_avoid(), 2);
  constexpr int kThreads = 8, kCalls = 1000;
  const size_t A = size_t(p->action_size());
  // Reference: one thread, one session per seed, the same call sequence.
  std::vector<std::vector<float>> ref(kThreads, std::vector<float>(kCalls * A));
  for (int th = 0; th < kThreads; ++th) {
    dia::Session s(*p, {uint64_t(1000 + th), false, 1});
    for (int c = 0; c < kCalls; ++c) {
      const auto obs = obs_for(*p, uint64_t(c % 7));
      ASSERT_EQ(s.act(obs.data(), ref[size_t(th)].data() + size_t(c) * A), dia::Status::kOk);
    }
  }
  std::vector<std::vector<float>> got(kThreads, std::vector<float>(kCalls * A));
  std::vector<std::thread> threads;
  for (int th = 0; th < kThreads; ++th)
    threads.emplace_back([&, th] {
      dia::Session s(*p, {uint64_t(1000 + th), false, 1});
      for (int c = 0; c < kCalls; ++c) {
        const auto obs = obs_for(*p, uint64_t(c % 7));
        s.act(obs.data(), got[size_t(th)].data() + size_t(c) * A);
      }
    });
  for (auto& t : threads) t.join();
  for (int th = 0; th < kThreads; ++th) EXPECT_TRUE(bits_equal(ref[size_t(th)], got[size_t(th)])) << "thread " << th;
}

// Batches of every size up to past two tile widths (the kernels' column tiles are 6 or
// 12 wide) equal sequential calls bit for bit, with chains, in both modes.
TEST(Determinism, BatchEqualsSequentialCalls) {
  for (int shape = 0; shape < 2; ++shape) {
    auto spec = small_avoid();
    if (shape == 1) {
      spec.mlp_dims = {40, 24};
      spec.residual_style = false;
      spec.activation = dia::Activation::kMish;
      spec.cond_steps = 2;
    }
    auto p = make_policy(spec, 3);
    const size_t A = size_t(p->action_size()), O = size_t(p->obs_size()), C = size_t(p->chain_size());
    for (bool det : {true, false}) {
      for (size_t n = 1; n <= 26; n += (n < 14 ? 1 : 6)) {
        dia::Session batch(*p, {7, det, 26}), seq(*p, {7, det, 1});
        batch.set_counter(5);
        seq.set_counter(5);
        std::vector<float> obs(n * O);
        for (size_t j = 0; j < n; ++j) {
          const auto o = obs_for(*p, j);
          std::copy(o.begin(), o.end(), obs.begin() + long(j * O));
        }
        std::vector<float> act_b(n * A), chain_b(n * C), act_s(n * A), chain_s(n * C);
        ASSERT_EQ(batch.act_batch(n, obs.data(), act_b.data(), chain_b.data()), dia::Status::kOk);
        for (size_t j = 0; j < n; ++j)
          ASSERT_EQ(seq.act(obs.data() + j * O, act_s.data() + j * A, chain_s.data() + j * C), dia::Status::kOk);
        EXPECT_TRUE(bits_equal(act_b, act_s)) << "n=" << n << " det=" << det << " shape=" << shape;
        EXPECT_TRUE(bits_equal(chain_b, chain_s)) << "n=" << n << " det=" << det << " shape=" << shape;
        EXPECT_EQ(batch.counter(), 5 + n);
        EXPECT_EQ(seq.counter(), 5 + n);
      }
    }
  }
}

TEST(Determinism, CounterResumesAndReseedRestarts) {
  auto p = make_policy(small_avoid(), 4);
  const auto obs = obs_for(*p, 0);
  const size_t A = size_t(p->action_size());
  dia::Session s(*p, {9, false, 1});
  std::vector<std::vector<float>> first(6, std::vector<float>(A));
  for (auto& v : first) ASSERT_EQ(s.act(obs.data(), v.data()), dia::Status::kOk);
  EXPECT_EQ(s.counter(), 6u);
  dia::Session r(*p, {9, false, 1});
  r.set_counter(3);
  std::vector<float> v(A);
  for (int i = 3; i < 6; ++i) {
    r.act(obs.data(), v.data());
    EXPECT_TRUE(bits_equal(v, first[size_t(i)]));
  }
  s.reseed(9);
  EXPECT_EQ(s.counter(), 0u);
  s.act(obs.data(), v.data());
  EXPECT_TRUE(bits_equal(v, first[0]));
  EXPECT_FALSE(bits_equal(first[0], first[1]));
}

TEST(Determinism, NormalizedVariantAgreesWithRaw) {
  auto p = make_policy(small_avoid(), 5);
  const auto obs = obs_for(*p, 1);
  const size_t A = size_t(p->action_size());
  std::vector<float> obs_n(obs.size()), raw(A), xn(A), raw2(A);
  p->normalize_obs(1, obs.data(), obs_n.data());
  dia::Session a(*p, {3, false, 1}), b(*p, {3, false, 1});
  ASSERT_EQ(a.act(obs.data(), raw.data()), dia::Status::kOk);
  ASSERT_EQ(b.act_batch_normalized(1, obs_n.data(), xn.data(), nullptr), dia::Status::kOk);
  p->unnormalize_action(1, xn.data(), raw2.data());
  EXPECT_TRUE(bits_equal(raw, raw2));
}

TEST(Determinism, ErrorsLeaveTheStreamUnchanged) {
  auto p = make_policy(small_avoid(), 6);
  auto obs = obs_for(*p, 0);
  const size_t A = size_t(p->action_size());
  dia::Session s(*p, {1, false, 2}), ref(*p, {1, false, 2});
  std::vector<float> v(A), w(A);
  auto bad = obs;
  bad[1] = std::numeric_limits<float>::quiet_NaN();
  const char* msg = nullptr;
  EXPECT_EQ(s.act(bad.data(), v.data(), nullptr, &msg), dia::Status::kNonFinite);
  ASSERT_NE(msg, nullptr);
  EXPECT_GT(std::strlen(msg), 0u);
  bad[1] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(s.act(bad.data(), v.data()), dia::Status::kNonFinite);
  EXPECT_EQ(s.act_batch(3, obs.data(), v.data(), nullptr), dia::Status::kInvalidArgument);
  EXPECT_EQ(s.act_batch(0, obs.data(), v.data(), nullptr), dia::Status::kInvalidArgument);
  EXPECT_EQ(s.act(nullptr, v.data()), dia::Status::kNullArgument);
  EXPECT_EQ(s.counter(), 0u);
  s.act(obs.data(), v.data());
  ref.act(obs.data(), w.data());
  EXPECT_TRUE(bits_equal(v, w));
}

}  // namespace

namespace {

// A digest of 64 exploring chains of a Mish model, printed so that two builds (default and
// -DDIA_NATIVE=ON) or two kernel paths (DIA_ISA=avx2|avx512|generic) can be compared: the
// kernels use the same operation sequence for every SIMD width, so the digests must match
// (docs/RUNTIME.md records the check; test_runtime_isa.cpp asserts it within one build).
TEST(Determinism, ChainDigestIsStable) {
  auto spec = small_avoid();
  spec.activation = dia::Activation::kMish;
  spec.obs_dim = 19;
  spec.action_dim = 7;
  auto p = make_policy(spec, 10);
  auto digest = [&] {
    dia::Session s(*p, {2024, false, 16});
    const size_t A = size_t(p->action_size()), O = size_t(p->obs_size());
    std::vector<float> obs(16 * O), act(16 * A);
    for (size_t i = 0; i < obs.size(); ++i) obs[i] = float(i % 13) * 0.1f - 0.6f;
    uint64_t h = 1469598103934665603ull;  // FNV-1a over the action bits
    for (int call = 0; call < 4; ++call) {
      EXPECT_EQ(s.act_batch(16, obs.data(), act.data(), nullptr), dia::Status::kOk);
      for (float v : act) {
        uint32_t b;
        std::memcpy(&b, &v, sizeof b);
        for (int k = 0; k < 4; ++k) h = (h ^ ((b >> (8 * k)) & 0xffu)) * 1099511628211ull;
      }
    }
    return h;
  };
  const uint64_t a = digest(), b = digest();
  EXPECT_EQ(a, b);
  std::printf("chain digest (kernel path %s, %d lanes): %016llx\n", dia::kernels::isa_name(p->isa()),
              dia::kernels::kernel_set(p->isa()).lanes, static_cast<unsigned long long>(a));
}

}  // namespace
