// The fixed chunking of the trainer's batched phases (trainer/nn/replicas.h, chunks_for):
// wide minibatches are cut into more chunks than nn::kChunks, so that each chunk's
// activations stay in the caches (issue 10). The chunk count is a function of the batch's
// shape alone; the results must match the four-chunk split up to rounding and stay the
// same bits for any thread count.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "runtime/ddpm.h"
#include "runtime/rng.h"
#include "step_batch_util.h"
#include "trainer/finetune/chunk_pool.h"
#include "trainer/finetune/ppo_update.h"

using namespace dia;
using namespace dia::finetune;

TEST(Chunks, ChunksForKeepsNarrowBatchesAtKChunksAndCapsWideChunks) {
  EXPECT_EQ(nn::chunks_for(625, 10), nn::kChunks);  // Avoid's PPO minibatch: unchanged
  EXPECT_EQ(nn::chunks_for(1, 10), nn::kChunks);
  EXPECT_EQ(nn::chunks_for(0, 10), nn::kChunks);
  EXPECT_EQ(nn::chunks_for(10, 0), nn::kChunks);
  EXPECT_EQ(nn::chunks_for(3, 100000), nn::kChunks);  // never more chunks than items need
  EXPECT_EQ(nn::chunks_for(5, 100000), 2 * nn::kChunks);
  EXPECT_EQ(nn::chunks_for(7500, 10), 20);  // Lift: 75,000 columns
  EXPECT_EQ(nn::chunks_for(5600, 10), 16);  // Kitchen: 56,000 columns
  for (const int items : {100, 1638, 1639, 7500, 5600, 12345})
    for (const int cols : {1, 10, 11}) {
      const int n = nn::chunks_for(items, cols);
      EXPECT_EQ(n % nn::kChunks, 0) << items << " x " << cols;
      int widest = 0;
      for (int c = 0; c < n; ++c) widest = std::max(widest, nn::chunk_range(items, c, n).size);
      // Whole items per chunk: at most one item past the cap.
      EXPECT_LE(widest * cols, nn::kChunkColumns + cols) << items << " x " << cols;
      if (n > nn::kChunks) {  // and no more chunks than the cap needs
        const int fewer = n - nn::kChunks;
        int w = 0;
        for (int c = 0; c < fewer; ++c) w = std::max(w, nn::chunk_range(items, c, fewer).size);
        EXPECT_GT(w * cols, nn::kChunkColumns) << items << " x " << cols;
      }
    }
}

namespace {

struct ChunkCase {
  static constexpr int Ta = 4, Da = 2, A = Ta * Da, O = 4, K = 5, M = 40;
  Dimensions d;
  nn::NetworkConfig nc;
  DdpmConstants ddpm;
  StepCoefficients coef;
  LogprobSpec spec;
  StepBatch b;  // M decisions x K steps, in (decision, k) order
  std::vector<float> adv, old;
  std::vector<float> clip = std::vector<float>(K, 0.04f);

  ChunkCase() {
    d.obs_dim = O;
    d.action_dim = Da;
    d.horizon_steps = Ta;
    d.act_steps = 3;
    d.cond_steps = 1;
    nc.mlp_dims = {32, 32, 32};
    nc.time_dim = 8;
    nc.activation_type = Activation::kMish;
    ddpm.denoising_steps = 10;
    ddpm.ft_denoising_steps = K;
    fill_cosine_schedule(10, ddpm);
    coef = step_coefficients(ddpm);
    spec.coef = &coef;
    spec.horizon_steps = Ta;
    spec.action_dim = Da;
    spec.act_steps = 3;
    PhiloxStream rng(5, 0);
    b = fttest::random_step_batch(A, O, K, M, rng);
    adv.resize(M * K);
    old.resize(M * K);
    for (auto& a : adv) a = rng.normal();
    for (auto& o : old) o = rng.normal();
  }
  nn::DiffusionMlp<float> actor() const {
    auto a = nn::make_actor<float>(d, nc);
    PhiloxStream rng(9, 0);
    a.init_pytorch(rng);
    return a;
  }
};

struct Result {
  std::vector<float> lp;
  std::vector<std::vector<float>> grad;
};

// One PPO minibatch's actor side through ChunkedActor with n_chunks chunks on n_threads.
Result run_chunked(const ChunkCase& s, int n_chunks, int n_threads) {
  auto actor = s.actor();
  ChunkedActor ca(actor, n_chunks);
  ChunkPool pool(n_threads);
  auto fill = [&](int c, StepBatch& sb) {
    const nn::Range r = nn::chunk_range(ChunkCase::M, c, ca.n_chunks());
    const int c0 = r.begin * ChunkCase::K, cols = r.size * ChunkCase::K;
    sb.X = s.b.X.middleCols(c0, cols);
    sb.XN = s.b.XN.middleCols(c0, cols);
    sb.OBS = s.b.OBS.middleCols(c0, cols);
    sb.t.assign(s.b.t.begin() + c0, s.b.t.begin() + c0 + cols);
  };
  Result r;
  ca.logprobs(pool, s.spec, fill, true);
  r.lp = ca.new_logprobs();
  // The old log-probs near the new ones, so both branches of the clip are taken.
  std::vector<float> old(r.lp.size());
  for (size_t i = 0; i < old.size(); ++i) old[i] = r.lp[i] + 0.05f * s.old[i];
  std::vector<float> g;
  const auto st = clipped_policy_loss(s.adv, r.lp, old, s.clip, ChunkCase::K, &g);
  EXPECT_GT(st.clipfrac, 0.0);
  EXPECT_LT(st.clipfrac, 1.0);
  ca.backward(pool, s.spec, g);
  for (const auto& p : actor.params()) r.grad.emplace_back(p.grad, p.grad + p.size);
  return r;
}

}  // namespace

TEST(ChunkedActor, ManyChunksMatchFourChunksAndOneThreadMatchesTwoBitForBit) {
  const ChunkCase s;
  const Result four = run_chunked(s, nn::kChunks, 1);
  const Result many1 = run_chunked(s, 5 * nn::kChunks, 1);  // 2 decisions per chunk
  const Result many2 = run_chunked(s, 5 * nn::kChunks, 2);
  const Result odd = run_chunked(s, 48, 2);  // more chunks than decisions: empty chunks
  ASSERT_EQ(four.lp.size(), static_cast<size_t>(ChunkCase::M * ChunkCase::K));
  for (const Result* r : {&many1, &many2, &odd}) {
    ASSERT_EQ(r->lp.size(), four.lp.size());
    for (size_t i = 0; i < four.lp.size(); ++i)
      EXPECT_NEAR(r->lp[i], four.lp[i], 1e-4 * (1 + std::abs(four.lp[i]))) << "column " << i;
    ASSERT_EQ(r->grad.size(), four.grad.size());
    for (size_t p = 0; p < four.grad.size(); ++p) {
      float scale = 0;
      for (const float g : four.grad[p]) scale = std::max(scale, std::abs(g));
      ASSERT_GT(scale, 0.0f) << "parameter " << p << " has no gradient";
      for (size_t i = 0; i < four.grad[p].size(); ++i)
        EXPECT_NEAR(r->grad[p][i], four.grad[p][i], 1e-4 * scale) << "parameter " << p << " [" << i << "]";
    }
  }
  // The thread count never changes a bit.
  EXPECT_EQ(many1.lp, many2.lp);
  EXPECT_EQ(many1.grad, many2.grad);
}
