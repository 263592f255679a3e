// Runtime benchmark (issue 2, section 7): per-chain latency at batch 1 (p50, p99) and
// per-chain cost at batch 50 for the paper's four configurations, against two references
// measured in the same binary on the same weight shapes:
//   - the streaming bound for batch 1: Eigen's fp32 row-major matrix-vector product over
//     exactly the weights a denoising step must read (W_x of the first layer, the hidden
//     layers, the output layer, of the actor that runs the step), K times in chain order;
//   - SGEMM throughput for batch 50: Eigen's GEMM on the same matrices with 50 columns.
// After the Google Benchmark table it prints each configuration's time as a ratio to its
// bound. Timing assertions live nowhere; this program only reports.
#include <benchmark/benchmark.h>

#if defined(__AVX512F__) && defined(__GNUC__) && !defined(__clang__)
// GCC 12's AVX-512 intrinsics (used inside Eigen's GEMM packing) trip a known
// -Wmaybe-uninitialized false positive on _mm512_undefined_ps(); see runtime/kernels.cpp.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "runtime/checkpoint/random_model.h"
#include "runtime/isa.h"
#include "runtime/kernels.h"
#include "runtime/policy.h"

namespace {

using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
constexpr int kBatch = 50;

struct Config {
  const char* name;
  dia::checkpoint::RandomModelSpec spec;
};

std::vector<Config> configs() {
  std::vector<Config> v;
  auto make = [](const char* name, int obs, int act, int ta, int h, int depth, dia::Activation a, int d, int K,
                 int Kft) {
    Config c{name, {}};
    c.spec.obs_dim = obs;
    c.spec.action_dim = act;
    c.spec.horizon_steps = ta;
    c.spec.act_steps = ta;
    c.spec.mlp_dims.assign(size_t(depth), h);
    c.spec.residual_style = true;
    c.spec.activation = a;
    c.spec.time_dim = d;
    c.spec.denoising_steps = K;
    c.spec.ft_denoising_steps = Kft;
    c.spec.task_name = name;
    return c;
  };
  v.push_back(make("avoid", 4, 2, 4, 512, 3, dia::Activation::kReLU, 16, 20, 10));
  v.push_back(make("lift", 19, 7, 4, 512, 3, dia::Activation::kMish, 16, 20, 10));
  v.push_back(make("square", 23, 7, 4, 1024, 3, dia::Activation::kMish, 32, 20, 10));
  v.push_back(make("one_leg", 58, 10, 8, 1024, 7, dia::Activation::kMish, 32, 100, 5));
  return v;
}

// One configuration's policy plus the reference matrices (per actor: the matrices one
// step streams).
struct Fixture {
  std::unique_ptr<dia::Policy> policy;
  std::vector<RowMat> mats[2];
  std::vector<float> obs;  // kBatch observations
  int K = 0, K_ft = 0;
  double step_bytes[2] = {0, 0}, step_flops[2] = {0, 0};
  double chain_bytes() const { return (K - K_ft) * step_bytes[0] + K_ft * step_bytes[1]; }
  double chain_flops() const { return (K - K_ft) * step_flops[0] + K_ft * step_flops[1]; }
};

Fixture& fixture(int idx) {
  static std::map<int, Fixture> cache;
  auto it = cache.find(idx);
  if (it != cache.end()) return it->second;
  Fixture& f = cache[idx];
  const Config c = configs()[size_t(idx)];
  dia::PolicyModel m = dia::checkpoint::make_random_model(c.spec, 1);
  f.K = m.ddpm.denoising_steps;
  f.K_ft = m.ddpm.ft_denoising_steps;
  const int A = m.dims.horizon_steps * m.dims.action_dim;
  for (int a = 0; a < 2; ++a) {
    const auto& layers = (a == 0 ? m.actor_pretrained : m.actor_finetuned).mlp.layers;
    for (size_t i = 0; i < layers.size(); ++i) {
      const auto& l = layers[i];
      const int cols = i == 0 ? A : l.in;  // the runtime streams only W_x of layer 0 per step
      RowMat w(l.out, cols);
      for (int r = 0; r < l.out; ++r)
        for (int k = 0; k < cols; ++k) w(r, k) = l.weight[size_t(r) * size_t(l.in) + size_t(k)];
      f.step_bytes[a] += double(w.size()) * sizeof(float);
      f.step_flops[a] += 2.0 * double(w.size());
      f.mats[a].push_back(std::move(w));
    }
  }
  std::string err;
  f.policy = dia::Policy::create(std::move(m), &err);
  if (!f.policy) {
    std::fprintf(stderr, "policy: %s\n", err.c_str());
    std::abort();
  }
  f.obs.resize(size_t(kBatch) * size_t(f.policy->obs_size()));
  for (size_t i = 0; i < f.obs.size(); ++i) f.obs[i] = float((i * 37 % 101) / 50.0 - 1.0);
  return f;
}

// Results for the ratio table: seconds per chain, medians of per-iteration times.
struct Results {
  double b1_p50 = 0, b1_p99 = 0, b50_per_chain = 0, gemv_chain = 0, gemm_per_chain = 0;  // wall
  double read_chain = 0;  // wall median of reading the chain's weights once per step
  double b1_cpu = 0, b50_cpu = 0, gemv_cpu = 0, gemm_cpu = 0;  // thread CPU medians, per chain
};
std::map<int, Results>& results() {
  static std::map<int, Results> r;
  return r;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, size_t(q * double(v.size() - 1) + 0.5));
  return v[i];
}

// Times every iteration (manual time = wall clock) and also its thread CPU time, keeping
// both per iteration for percentiles. On a shared machine the median is far more stable
// than the mean, and the thread CPU time excludes the time the thread was preempted.
struct Times {
  std::vector<double> wall, cpu;
};
inline double thread_cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}
template <class F>
Times timed_loop(benchmark::State& state, F&& body) {
  Times t;
  t.wall.reserve(1 << 16);
  t.cpu.reserve(1 << 16);
  for (auto _ : state) {
    const double c0 = thread_cpu_seconds();
    const auto t0 = std::chrono::steady_clock::now();
    body();
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double dc = thread_cpu_seconds() - c0;
    state.SetIterationTime(dt);
    if (t.wall.size() < t.wall.capacity()) {
      t.wall.push_back(dt);
      t.cpu.push_back(dc);
    }
  }
  return t;
}

void BM_Chain_Batch1(benchmark::State& state) {
  Fixture& f = fixture(int(state.range(0)));
  dia::Session s(*f.policy, {1, false, 1});
  std::vector<float> act(size_t(f.policy->action_size()));
  const auto times = timed_loop(state, [&] {
    s.act(f.obs.data(), act.data());
    benchmark::DoNotOptimize(act.data());
  });
  Results& r = results()[int(state.range(0))];
  r.b1_p50 = percentile(times.wall, 0.50);
  r.b1_p99 = percentile(times.wall, 0.99);
  r.b1_cpu = percentile(times.cpu, 0.50);
  state.counters["p50_us"] = r.b1_p50 * 1e6;
  state.counters["p99_us"] = r.b1_p99 * 1e6;
  state.counters["GB/s@p50"] = f.chain_bytes() / r.b1_p50 * 1e-9;
}

void BM_Chain_Batch50(benchmark::State& state) {
  Fixture& f = fixture(int(state.range(0)));
  dia::Session s(*f.policy, {1, false, kBatch});
  std::vector<float> act(size_t(kBatch) * size_t(f.policy->action_size()));
  const auto times = timed_loop(state, [&] {
    s.act_batch(kBatch, f.obs.data(), act.data(), nullptr);
    benchmark::DoNotOptimize(act.data());
  });
  Results& r = results()[int(state.range(0))];
  r.b50_per_chain = percentile(times.wall, 0.5) / kBatch;
  r.b50_cpu = percentile(times.cpu, 0.5) / kBatch;
  state.counters["p50_us/chain"] = r.b50_per_chain * 1e6;
  state.counters["GFLOP/s@p50"] = f.chain_flops() / r.b50_per_chain * 1e-9;
}

// Streaming bound: every matrix of the step's actor once per step, K steps in chain order.
// Which actor denoising step k (in sampling order) runs: 1 = fine-tuned, 0 = pre-trained.
int actor_of(const Fixture& f, int k) { return (f.K - 1 - k) < f.K_ft ? 1 : 0; }

// Eigen's plain product over the chain's weights, K steps in chain order, each layer times
// `cols` constant columns: cols = 1 is the GEMV streaming bound, kBatch the SGEMM reference.
Times chain_matmul_times(benchmark::State& state, Fixture& f, int cols) {
  std::vector<Eigen::MatrixXf> xs[2], ys[2];
  for (int a = 0; a < 2; ++a)
    for (const RowMat& w : f.mats[a]) {
      xs[a].push_back(Eigen::MatrixXf::Constant(w.cols(), cols, 0.5f));
      ys[a].push_back(Eigen::MatrixXf::Zero(w.rows(), cols));
    }
  return timed_loop(state, [&] {
    for (int k = 0; k < f.K; ++k) {
      const int a = actor_of(f, k);
      for (size_t i = 0; i < f.mats[a].size(); ++i) {
        ys[a][i].noalias() = f.mats[a][i] * xs[a][i];
        benchmark::DoNotOptimize(ys[a][i].data());
      }
    }
    benchmark::ClobberMemory();
  });
}

void BM_Bound_GEMV(benchmark::State& state) {
  Fixture& f = fixture(int(state.range(0)));
  const auto times = chain_matmul_times(state, f, 1);
  Results& r = results()[int(state.range(0))];
  r.gemv_chain = percentile(times.wall, 0.5);
  r.gemv_cpu = percentile(times.cpu, 0.5);
  state.counters["p50_us"] = r.gemv_chain * 1e6;
  state.counters["GB/s@p50"] = f.chain_bytes() / r.gemv_chain * 1e-9;
}

// Raw read bandwidth over the same weights in the same order (a plain vectorised sum with
// 8 accumulators): what any batch-1 implementation at fp32 must at least spend.
void BM_Bound_Read(benchmark::State& state) {
  Fixture& f = fixture(int(state.range(0)));
  const auto times = timed_loop(state, [&] {
    for (int k = 0; k < f.K; ++k) {
      for (const RowMat& w : f.mats[actor_of(f, k)]) {
        const Eigen::Map<const Eigen::ArrayXf> v(w.data(), w.size());
        float sum = v.sum();
        benchmark::DoNotOptimize(sum);
      }
    }
  });
  Results& r = results()[int(state.range(0))];
  r.read_chain = percentile(times.wall, 0.5);
  state.counters["p50_us"] = r.read_chain * 1e6;
  state.counters["GB/s@p50"] = f.chain_bytes() / r.read_chain * 1e-9;
}

// SGEMM throughput: the same matrices times 50 columns, K steps in chain order.
void BM_Bound_SGEMM(benchmark::State& state) {
  Fixture& f = fixture(int(state.range(0)));
  const auto times = chain_matmul_times(state, f, kBatch);
  Results& r = results()[int(state.range(0))];
  r.gemm_per_chain = percentile(times.wall, 0.5) / kBatch;
  r.gemm_cpu = percentile(times.cpu, 0.5) / kBatch;
  state.counters["p50_us/chain"] = r.gemm_per_chain * 1e6;
  state.counters["GFLOP/s@p50"] = f.chain_flops() / r.gemm_per_chain * 1e-9;
}

void register_all() {
  const int n = int(configs().size());
  for (int i = 0; i < n; ++i) {
    const std::string c = configs()[size_t(i)].name;
    const double min_time = i == 3 ? 3.0 : 1.0;  // one-leg chains take ~0.1 s
    benchmark::RegisterBenchmark(("BM_Chain_Batch1/" + c).c_str(), BM_Chain_Batch1)
        ->Arg(i)->UseManualTime()->MinTime(min_time)->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark(("BM_Bound_GEMV/" + c).c_str(), BM_Bound_GEMV)
        ->Arg(i)->UseManualTime()->MinTime(min_time)->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark(("BM_Bound_Read/" + c).c_str(), BM_Bound_Read)
        ->Arg(i)->UseManualTime()->MinTime(min_time)->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark(("BM_Chain_Batch50/" + c).c_str(), BM_Chain_Batch50)
        ->Arg(i)->UseManualTime()->MinTime(min_time)->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_Bound_SGEMM/" + c).c_str(), BM_Bound_SGEMM)
        ->Arg(i)->UseManualTime()->MinTime(min_time)->Unit(benchmark::kMillisecond);
  }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  register_all();
  benchmark::RunSpecifiedBenchmarks();
  {  // the path the policies above were built with (run-time dispatch, runtime/isa.h)
    dia::kernels::Isa isa = dia::kernels::best_isa();
    dia::kernels::isa_from_environment(&isa, nullptr);
    std::printf("\nKernel path: %s, %d SIMD lanes per vector (DIA_ISA=avx512|avx2|generic forces one)\n",
                dia::kernels::isa_name(isa), dia::kernels::kernel_set(isa).lanes);
  }
  std::printf("%-8s %10s %10s %10s %9s %9s %10s %9s | %11s %11s %9s %9s\n", "config", "b1 p50 us",
              "b1 p99 us", "GEMV us", "ratio", "ratio cpu", "read us", "vs read", "b50 us/ch", "SGEMM us/ch", "frac", "frac cpu");
  for (const auto& [idx, r] : results()) {
    const char* name = configs()[size_t(idx)].name;
    auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
    std::printf("%-8s %10.1f %10.1f %10.1f %9.3f %9.3f %10.1f %9.3f | %11.2f %11.2f %9.3f %9.3f\n", name,
                r.b1_p50 * 1e6, r.b1_p99 * 1e6, r.gemv_chain * 1e6, ratio(r.b1_p50, r.gemv_chain),
                ratio(r.b1_cpu, r.gemv_cpu), r.read_chain * 1e6, ratio(r.b1_p50, r.read_chain),
                r.b50_per_chain * 1e6, r.gemm_per_chain * 1e6, ratio(r.gemm_per_chain, r.b50_per_chain),
                ratio(r.gemm_cpu, r.b50_cpu));
  }
  std::printf("ratio: batch-1 chain median over the median Eigen GEMV streaming time of the same weights "
              "(target <= 1.25 for avoid); 'cpu' = the same with thread CPU time;\n"
              "'vs read' = the same median over the median time of merely reading those weights.\n"
              "frac: Eigen SGEMM time over the batch-50 sampler's time per chain = the fraction of SGEMM "
              "throughput reached (target >= 0.70).\n");
  benchmark::Shutdown();
  return 0;
}
