// Env throughput of the MuJoCo tasks (Avoid, Lift, Kitchen on the arm and with the floating
// gripper). Per core: one env stepped on the calling thread; Kitchen-on-arm is printed
// against the gripper Kitchen of the same run and against the target of a paper iteration
// (40 envs x 280 steps = 11,200 env steps in <= 3 s on one core; models/README.md "Tests and
// benchmark").
// VecEnv: 50 envs (DPPO's Avoid n_envs) in chunks of 4 (act_steps), 1 vs 2 threads; the
// speed-up is the ratio of the two, printed after the table. Items = env steps.
//
//   build/bin/dia_bench_models [--benchmark_min_time=2]
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "models/env.h"
#include "models/kitchen/kitchen_demos.h"
#include "models/kitchen/kitchen_env.h"
#include "models/rng.h"

using namespace dia::models;

namespace {

// Actions like a policy's: small random Avoid deltas, moderate Lift and Kitchen commands.
std::vector<float> random_actions(const std::string& task, int da, int n, uint64_t seed) {
  Rng rng(seed);
  const bool avoid = task == "avoid";
  std::vector<float> a(static_cast<std::size_t>(n) * da);
  for (auto& v : a) v = static_cast<float>(avoid ? rng.uniform(-0.01, 0.014) : rng.uniform(-0.5, 0.5));
  return a;
}

EnvOptions with_robot(const std::string& robot) {
  EnvOptions o;
  o.robot = robot;
  return o;
}

void BM_EnvStep(benchmark::State& state, const std::string& task, const std::string& robot) {
  auto env = make_env(task, with_robot(robot));
  env->reset(0);
  const int da = env->action_dim();
  const auto actions = random_actions(task, da, 1000, 1);
  std::size_t k = 0;
  uint64_t episode = 0;
  for (auto _ : state) {
    if (env->done()) env->reset(++episode);
    benchmark::DoNotOptimize(env->step(actions.data() + (k % 1000) * da, da));
    ++k;
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()));
}

void BM_VecEnvChunks(benchmark::State& state, const std::string& task) {
  const int n_envs = 50, act_steps = 4;
  VecEnv venv(task, n_envs, static_cast<int>(state.range(0)));
  venv.reset_all(0);
  const auto actions = random_actions(task, venv.action_dim(), n_envs * act_steps, 2);
  ChunkResults r;
  for (auto _ : state) {
    venv.step_chunks(actions.data(), actions.size(), act_steps, r);
    benchmark::DoNotOptimize(r.reward.data());
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * n_envs * act_steps);
}

// Kitchen with contacts: a Complete demonstration's actions replayed (microwave door,
// kettle grasp and carry, light switch, slide door), the episode restarted when it ends.
void BM_KitchenDemoReplay(benchmark::State& state) {
  const Demo d = kitchen::make_demo("kitchen", {kitchen::kMicrowave, kitchen::kKettle, kitchen::kLightSwitch,
                                                kitchen::kSlideCabinet},
                                    kitchen::Style{}, 0);
  KitchenEnv env;  // the floating gripper (its demonstrators)
  env.reset(0);
  int t = 0;
  for (auto _ : state) {
    if (env.done() || t >= d.num_steps) {
      env.reset(0);
      t = 0;
    }
    benchmark::DoNotOptimize(env.step(d.actions.data() + static_cast<std::size_t>(t) * kitchen::kActionDim,
                                      kitchen::kActionDim));
    ++t;
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()));
}

// Keeps each run's items/s so main() can print the thread speed-ups.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      const auto it = r.counters.find("items_per_second");
      if (it != r.counters.end()) rate[r.benchmark_name()] = it->second.value;
    }
  }
  std::map<std::string, double> rate;
};

}  // namespace

BENCHMARK_CAPTURE(BM_EnvStep, avoid, std::string("avoid"), std::string());
BENCHMARK_CAPTURE(BM_EnvStep, lift, std::string("lift"), std::string());
BENCHMARK_CAPTURE(BM_EnvStep, kitchen_gripper, std::string("kitchen"), std::string("gripper"));
BENCHMARK_CAPTURE(BM_EnvStep, kitchen_panda, std::string("kitchen"), std::string("panda"));
BENCHMARK(BM_KitchenDemoReplay);
BENCHMARK_CAPTURE(BM_VecEnvChunks, avoid, std::string("avoid"))->Arg(1)->Arg(2)->UseRealTime();
BENCHMARK_CAPTURE(BM_VecEnvChunks, lift, std::string("lift"))->Arg(1)->Arg(2)->UseRealTime();
BENCHMARK_CAPTURE(BM_VecEnvChunks, kitchen, std::string("kitchen"))->Arg(1)->Arg(2)->UseRealTime();

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  RatioReporter rep;
  benchmark::RunSpecifiedBenchmarks(&rep);
  const auto arm = rep.rate.find("BM_EnvStep/kitchen_panda"), grip = rep.rate.find("BM_EnvStep/kitchen_gripper");
  if (arm != rep.rate.end() && grip != rep.rate.end()) {
    std::printf("Kitchen on the arm, one env: %.0f env steps/s per core = %.2fx the gripper Kitchen's %.0f; "
                "a paper iteration (11,200 env steps) takes %.2f s of one core (target <= 3 s: %s)\n",
                arm->second, arm->second / grip->second, grip->second, 11200.0 / arm->second,
                11200.0 / arm->second <= 3.0 ? "met" : "not met");
  }
  for (const char* task : {"avoid", "lift", "kitchen"}) {
    const std::string base = std::string("BM_VecEnvChunks/") + task;
    const auto one = rep.rate.find(base + "/1/real_time"), two = rep.rate.find(base + "/2/real_time");
    if (one != rep.rate.end() && two != rep.rate.end()) {
      std::printf("%s VecEnv(50 envs) speed-up 1 -> 2 threads: %.2fx (%.0f -> %.0f env steps/s)\n",
                  task, two->second / one->second, one->second, two->second);
    }
  }
  benchmark::Shutdown();
  return 0;
}
