// VecEnv: DPPO MultiStep chunk semantics, auto-reset, and bit-identical results for any
// thread count.
#include <gtest/gtest.h>

#include <cstring>
#include <limits>

#include "models/env.h"
#include "models/rng.h"

using namespace dia::models;

namespace {

// A deterministic batch of small random deltas (Avoid scale) for chunk c.
std::vector<float> chunk_actions(int n_envs, int act_steps, int da, int c) {
  Rng rng(1000 + static_cast<uint64_t>(c));
  std::vector<float> a(static_cast<std::size_t>(n_envs) * act_steps * da);
  for (auto& v : a) v = static_cast<float>(rng.uniform(-0.012, 0.016));
  return a;
}

struct Trace {
  std::vector<float> obs, final_obs;
  std::vector<double> reward, best;
  std::vector<uint8_t> done, success;
  std::vector<int> steps;
  std::vector<float> eef;
};

Trace run(const std::string& task, int n_envs, int n_threads, int act_steps, int chunks,
          const EnvOptions& opt = {}) {
  VecEnv venv(task, n_envs, n_threads, opt);
  Trace t;
  t.obs = venv.reset_all(7);
  ChunkResults r;
  for (int c = 0; c < chunks; ++c) {
    const auto a = chunk_actions(n_envs, act_steps, venv.action_dim(), c);
    venv.step_chunks(a.data(), a.size(), act_steps, r);
    t.obs.insert(t.obs.end(), r.obs.begin(), r.obs.end());
    t.final_obs.insert(t.final_obs.end(), r.final_obs.begin(), r.final_obs.end());
    t.reward.insert(t.reward.end(), r.reward.begin(), r.reward.end());
    t.best.insert(t.best.end(), r.best_step_reward.begin(), r.best_step_reward.end());
    t.done.insert(t.done.end(), r.done.begin(), r.done.end());
    t.success.insert(t.success.end(), r.success.begin(), r.success.end());
    t.steps.insert(t.steps.end(), r.steps_executed.begin(), r.steps_executed.end());
    for (const auto& infos : r.infos) {
      for (const auto& i : infos) {
        t.eef.push_back(i.eef_x);
        t.eef.push_back(i.eef_y);
      }
    }
  }
  return t;
}

template <class T>
bool bit_equal(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

}  // namespace

TEST(VecEnv, ChunkMatchesSingleEnvStepping) {
  const int n = 3, act = 4, da = 2;
  VecEnv venv("avoid", n, 2);
  venv.reset_all(3);
  std::vector<std::unique_ptr<Env>> ref;
  for (int i = 0; i < n; ++i) {
    ref.push_back(make_env("avoid"));
    ref.back()->reset(derive_seed(3, i, 0));
  }
  for (int c = 0; c < 5; ++c) {
    const auto a = chunk_actions(n, act, da, c);
    const ChunkResults r = venv.step_chunks(a, act);
    for (int i = 0; i < n; ++i) {
      double sum = 0, best = -1e9;
      StepResult s;
      for (int k = 0; k < act; ++k) {
        s = ref[i]->step(a.data() + (i * act + k) * da, da);
        sum += s.reward;
        best = std::max(best, s.reward);
      }
      EXPECT_EQ(r.reward[i], sum);
      EXPECT_EQ(r.best_step_reward[i], best);
      EXPECT_EQ(r.steps_executed[i], act);
      ASSERT_EQ(r.infos[i].size(), 4u);
      for (int d = 0; d < 4; ++d) EXPECT_EQ(r.obs[i * 4 + d], s.obs[d]);
      EXPECT_EQ(r.done[i], 0);
    }
  }
}

TEST(VecEnv, ChunkStopsAtEpisodeEndAndAutoResets) {
  // 100-step episodes in chunks of 8: the 13th chunk runs 4 actions, then resets.
  VecEnv venv("avoid", 2, 1);
  const auto first = venv.reset_all(0);
  ChunkResults r;
  for (int c = 0; c < 13; ++c) {
    const auto a = chunk_actions(2, 8, 2, c);
    venv.step_chunks(a.data(), a.size(), 8, r);
    if (c < 12) {
      EXPECT_EQ(r.steps_executed[0], 8);
      EXPECT_EQ(r.done[0], 0);
    }
  }
  EXPECT_EQ(r.steps_executed[0], 4);
  EXPECT_EQ(r.truncated[0], 1);
  EXPECT_EQ(r.terminated[0], 0);
  EXPECT_EQ(r.done[0], 1);
  EXPECT_EQ(r.infos[0].back().elapsed_steps, 100);
  // Next obs = the new episode's first obs; the finished episode's last one is kept.
  for (int d = 0; d < 4; ++d) EXPECT_EQ(r.obs[d], first[d]);
  EXPECT_NE(r.final_obs[1], first[1]);
  // The new episode runs a full chunk.
  const auto a = chunk_actions(2, 8, 2, 99);
  venv.step_chunks(a.data(), a.size(), 8, r);
  EXPECT_EQ(r.steps_executed[0], 8);
  EXPECT_EQ(r.infos[0].back().elapsed_steps, 8);
}

TEST(VecEnv, BitIdenticalAcrossThreadCounts) {
  // 30 chunks of 4 = 120 steps: every env passes an auto-reset.
  const Trace t1 = run("avoid", 6, 1, 4, 30);
  const Trace t2 = run("avoid", 6, 2, 4, 30);
  const Trace t4 = run("avoid", 6, 4, 4, 30);
  for (const Trace* t : {&t2, &t4}) {
    EXPECT_TRUE(bit_equal(t1.obs, t->obs));
    EXPECT_TRUE(bit_equal(t1.final_obs, t->final_obs));
    EXPECT_TRUE(bit_equal(t1.reward, t->reward));
    EXPECT_TRUE(bit_equal(t1.best, t->best));
    EXPECT_TRUE(bit_equal(t1.done, t->done));
    EXPECT_TRUE(bit_equal(t1.success, t->success));
    EXPECT_TRUE(bit_equal(t1.steps, t->steps));
    EXPECT_TRUE(bit_equal(t1.eef, t->eef));
  }
  // The trace is not trivial: the rods moved and episodes ended.
  int dones = 0;
  for (auto d : t1.done) dones += d;
  EXPECT_EQ(dones, 6);
  EXPECT_NE(t1.obs[3], t1.obs[t1.obs.size() - 1]);
}

TEST(VecEnv, LiftBitIdenticalAcrossThreadCountsWithRandomResets) {
  EnvOptions opt;
  opt.max_episode_steps = 10;  // an episode = 3 chunks (4 + 4 + 2 steps): 4 per env
  const Trace t1 = run("lift", 4, 1, 4, 12, opt);
  const Trace t2 = run("lift", 4, 2, 4, 12, opt);
  const Trace t3 = run("lift", 4, 3, 4, 12, opt);
  for (const Trace* t : {&t2, &t3}) {
    EXPECT_TRUE(bit_equal(t1.obs, t->obs));
    EXPECT_TRUE(bit_equal(t1.final_obs, t->final_obs));
    EXPECT_TRUE(bit_equal(t1.done, t->done));
    EXPECT_TRUE(bit_equal(t1.steps, t->steps));
  }
  // Env i's cube differs from env j's (seeded per index), and episodes differ per reset.
  const int d = 19, cube_x = 9;
  EXPECT_NE(t1.obs[0 * d + cube_x], t1.obs[1 * d + cube_x]);
  int dones = 0;
  for (auto x : t1.done) dones += x;
  EXPECT_EQ(dones, 4 * 4);  // 4 envs x 4 episode ends, each followed by an auto-reset
}

TEST(VecEnv, ResetAllIsReproducible) {
  VecEnv a("lift", 3, 2), b("lift", 3, 1);
  EXPECT_EQ(a.reset_all(11), b.reset_all(11));
  EXPECT_NE(a.reset_all(11), b.reset_all(12));
}

TEST(VecEnv, RejectsBadBatches) {
  VecEnv venv("avoid", 2, 2);
  std::vector<float> a(2 * 4 * 2, 0.f);
  EXPECT_THROW(venv.step_chunks(a, 4), std::logic_error);  // before reset_all
  venv.reset_all(0);
  EXPECT_THROW(venv.step_chunks(std::vector<float>(15, 0.f), 4), std::invalid_argument);
  a[5] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(venv.step_chunks(a, 4), std::invalid_argument);
  EXPECT_EQ(venv.env(0).observation()[1], -0.28f);  // nothing stepped on a bad batch
  a[5] = 0.f;
  EXPECT_NO_THROW(venv.step_chunks(a, 4));
  EXPECT_THROW(VecEnv("nope", 2, 1), std::invalid_argument);
  EXPECT_THROW(VecEnv("avoid", 0, 1), std::invalid_argument);
}

TEST(ThreadPool, RunsEveryIndexOnceAndRethrows) {
  ThreadPool pool(3);
  for (int rep = 0; rep < 50; ++rep) {
    std::vector<int> hit(37, 0);
    pool.run(37, [&](int i) { hit[i]++; });
    for (int h : hit) ASSERT_EQ(h, 1);
  }
  EXPECT_THROW(pool.run(10, [](int i) { if (i == 4) throw std::runtime_error("x"); }),
               std::runtime_error);
  std::vector<int> hit(5, 0);
  pool.run(5, [&](int i) { hit[i]++; });  // still usable after an exception
  for (int h : hit) EXPECT_EQ(h, 1);
  EXPECT_THROW(ThreadPool(0), std::invalid_argument);
}

TEST(DeriveSeed, DistinctStreams) {
  EXPECT_NE(derive_seed(1, 0, 0), derive_seed(1, 1, 0));
  EXPECT_NE(derive_seed(1, 0, 1), derive_seed(1, 1, 0));
  EXPECT_NE(derive_seed(1, 0, 0), derive_seed(2, 0, 0));
  EXPECT_EQ(derive_seed(5, 3, 2), derive_seed(5, 3, 2));
}
