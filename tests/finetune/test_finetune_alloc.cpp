// Issue 10, "buffers reused": after the first iteration, the advantage, PPO-update and
// critic stages of a fine-tuning iteration do no heap allocation (the trainer's worker
// threads included). The hooks of alloc_hooks.h count every operator new and malloc while
// a stage runs; FinetuneOptions::on_stage marks the stages.
#include <gtest/gtest.h>

#include <array>
#include <filesystem>
#include <vector>

#include "ft_test_util.h"
#include "trainer/finetune/finetune.h"
#include "trainer/nn/networks.h"
// Last: the replacement malloc family must follow the system headers' declarations.
#include "tests/common/alloc_hooks.h"

using namespace dia;
using namespace dia::finetune;

namespace {

// The loop tests' small Avoid configuration (10 envs x 25 decisions, K_ft 5) with the
// actor trained from the first iteration, so every stage runs its full path at itr 1, 2,
// and gradient clipping on (its pass must not allocate either).
const std::vector<std::string> kOverrides = {"train.n_critic_warmup_itr=0", "train.n_threads=2",
                                             "train.save_model_freq=100", "train.max_grad_norm=1.0",
                                             "dia.alpha=0.5"};
std::string yaml(const std::string& method, const std::string& logdir) {
  return fttest::small_avoid_yaml(method, logdir);
}

constexpr int kStages = 5;
using Counts = std::array<long, kStages>;

// Allocations per stage for every iteration of a 3-iteration run.
std::vector<Counts> stage_allocations(const std::string& method) {
  const std::string dir =
      (std::filesystem::temp_directory_path() / ("dia_ft_alloc_" + method)).string();
  std::filesystem::remove_all(dir);
  const std::string text = yaml(method, dir);
  auto c = config::Config::from_string(text, kOverrides);
  const FinetuneConfig cfg = load_finetune_config(c);
  Finetuner ft(cfg, fttest::small_avoid_bc(), text);
  std::vector<Counts> out(1, Counts{});
  FinetuneOptions o;
  o.progress = false;
  o.plot = false;
  o.on_stage = [&](Stage s, bool begin) {
    if (begin) {
      alloc_hooks::g_allocs = 0;
      alloc_hooks::g_counting = true;
    } else {
      alloc_hooks::g_counting = false;
      out.back()[static_cast<int>(s)] = alloc_hooks::g_allocs.load();
    }
  };
  o.on_iteration = [&](const IterationMetrics&) {
    out.push_back(Counts{});
#ifdef DIA_ALLOC_TRACE
    write(2, "=ITR=\n", 6);
#endif
  };
  ft.run(o);
  out.pop_back();
  std::filesystem::remove_all(dir);
  return out;
}

void expect_no_allocation_after_first(const std::string& method) {
#if defined(DIA_TEST_ASAN)
  GTEST_SKIP() << "ASan owns malloc; the count would be partial";
#endif
  const auto counts = stage_allocations(method);
  ASSERT_EQ(counts.size(), 3u);
  // The first iteration sizes every workspace: it must allocate (else the hooks are not
  // in use and this test could not fail).
  EXPECT_GT(counts[0][static_cast<int>(Stage::kUpdate)], 0);
  for (size_t i = 1; i < counts.size(); ++i) {
    EXPECT_EQ(counts[i][static_cast<int>(Stage::kUpdate)], 0)
        << method << " itr " << i << ": PPO update";
    EXPECT_EQ(counts[i][static_cast<int>(Stage::kAdvantages)], 0)
        << method << " itr " << i << ": advantages";
    EXPECT_EQ(counts[i][static_cast<int>(Stage::kCritics)], 0)
        << method << " itr " << i << ": DIA critics";
  }
}

}  // namespace

TEST(FinetuneAlloc, HooksSeeAllocations) {
  alloc_hooks::g_allocs = 0;
  alloc_hooks::g_counting = true;
  auto* v = new std::vector<int>(100);
  delete v;
  alloc_hooks::g_counting = false;
  EXPECT_GE(alloc_hooks::g_allocs.load(), 2);
}

TEST(FinetuneAlloc, DppoStagesAllocateNothingAfterFirstIteration) {
  expect_no_allocation_after_first("dppo");
}
TEST(FinetuneAlloc, DiaStagesAllocateNothingAfterFirstIteration) {
  expect_no_allocation_after_first("dia");
}

// The loop tests' networks are narrow, so their GEMMs pack into blocks below Eigen's
// default stack limit anyway. The paper's actor ([512]^3, 1563 columns: one update chunk of
// Avoid) has blocks of ~0.5-0.9 MB, which Eigen heap-allocates on every product unless
// EIGEN_STACK_ALLOCATION_LIMIT is raised (trainer/CMakeLists.txt): forward + backward of the
// second pass must allocate nothing.
TEST(FinetuneAlloc, PaperSizeActorPassAllocatesNothingAfterTheFirst) {
#if defined(DIA_TEST_ASAN)
  GTEST_SKIP() << "ASan owns malloc; the count would be partial";
#endif
  Dimensions d;
  d.obs_dim = 4;
  d.action_dim = 2;
  d.horizon_steps = 4;
  d.act_steps = 4;
  d.cond_steps = 1;
  auto actor = nn::make_actor<float>(d, nn::NetworkConfig{{512, 512, 512}, 16, Activation::kReLU, true});
  PhiloxStream rng(1, 0);
  actor.init_pytorch(rng);
  const int cols = 1563;
  const nn::Mat<float> x = nn::Mat<float>::Random(8, cols), obs = nn::Mat<float>::Random(4, cols);
  const nn::Mat<float> dy = nn::Mat<float>::Random(8, cols);
  std::vector<int> t(cols);
  for (int i = 0; i < cols; ++i) t[i] = i % 10;
  auto pass = [&] {
    actor.forward(x, t, obs);
    actor.zero_grad();
    actor.backward(dy);
  };
  pass();
  alloc_hooks::g_allocs = 0;
  alloc_hooks::g_counting = true;
  pass();
  alloc_hooks::g_counting = false;
  EXPECT_EQ(alloc_hooks::g_allocs.load(), 0);
}

// Issue 16 (include/dia_train.h, "Allocation"): driven through the per-decision interface
// (EnvSource::kExternal, what the training C ABI calls), only the first act of an iteration
// allocates (the rollout policy and session) and, in the first iteration only, the last
// observe (the carried episode state); every other act and observe allocates nothing.
TEST(FinetuneAlloc, ExternalActObserveAllocateOnlyAtRolloutStart) {
#if defined(DIA_TEST_ASAN)
  GTEST_SKIP() << "ASan owns malloc; the count would be partial";
#endif
  auto c = config::Config::from_string(yaml("dia", ""), kOverrides);
  FinetuneConfig cfg = load_finetune_config(c);
  cfg.logdir.clear();  // no run directory
  Finetuner ft(cfg, fttest::small_avoid_bc(), "", EnvSource::kExternal);
  const int N = cfg.n_envs, O = 4, A = 8;
  std::vector<float> obs(static_cast<size_t>(N) * O), actions(static_cast<size_t>(N) * A);
  std::vector<double> rewards(N, 0.25);
  std::vector<uint8_t> none(N, 0);
  std::vector<int> steps(N, 4), success(N, -1);
  for (int itr = 0; itr < 2; ++itr) {
    for (int t = 0; t < cfg.n_steps; ++t) {
      for (int i = 0; i < N * O; ++i) obs[i] = 0.01f * static_cast<float>((i + t) % 7);
      alloc_hooks::g_allocs = 0;
      alloc_hooks::g_counting = true;
      ft.act(obs.data(), actions.data());
      alloc_hooks::g_counting = false;
      if (t > 0) {
        EXPECT_EQ(alloc_hooks::g_allocs.load(), 0) << "act, iteration " << itr << ", decision " << t;
      } else {
        EXPECT_GT(alloc_hooks::g_allocs.load(), 0) << "the hooks saw no rollout policy being built";
      }
      ChunkOutcome o;
      o.reward = rewards.data();
      o.terminated = none.data();
      o.truncated = none.data();
      o.next_obs = obs.data();
      o.steps_executed = steps.data();
      o.success_step = success.data();
      alloc_hooks::g_allocs = 0;
      alloc_hooks::g_counting = true;
      ft.observe(o);
      alloc_hooks::g_counting = false;
      if (itr > 0 || t + 1 < cfg.n_steps) {
        EXPECT_EQ(alloc_hooks::g_allocs.load(), 0) << "observe, iteration " << itr << ", decision " << t;
      }
    }
    ft.update();
  }
  EXPECT_EQ(ft.metrics().size(), 2u);
}
