// dia_bench_finetune (issue 10, item 4): one paper-config fine-tuning iteration per run
// (Avoid M1 DPPO and DIA; Lift with --lift), each stage's wall time next to its bound
// measured on this machine in the same run, and the ratio measured / bound.
//
// Bounds (2 cores): the FLOPs a stage must do, counted from the config and the network
// shapes (every Linear: 2 in out per column forward, 4 in out backward; the time MLPs
// included, elementwise work not), divided by the 2-thread SGEMM rate on the update's chunk
// shape, measured right before and right after that run (the better of the two: the load
// of the shared machine moves); the rollout adds its env steps divided by twice the
// one-thread MuJoCo step rate measured here. The base policy is a random actor of the
// paper's shape (runtime/checkpoint/random_model.h presets), which costs what a trained one
// costs.
//
// Each stage's time is the minimum over --repeat measured iterations of one run,
// iterations 1..R after an unmeasured iteration 0 (Avoid's trains only the critics, N_warm
// 1; Lift's first-touches every workspace, which costs a few percent more), since on a
// shared machine a single iteration's stage times move by 20% between identical runs.
// --lift-repeat R sets Lift's R apart (default 1: a Lift iteration takes a minute). The
// update's share of the SGEMM rate is given twice: against the run's rate (the bound's), and
// iteration by iteration against the rate measured right before and right after that update
// (between stages, outside their timers): on a shared machine the run's rate, measured seconds
// away from the updates, can miss a change of load that the paired one sees. The last lines compare DIA with DPPO twice: measured, and at the
// bound, which is the ratio DIA's critics allow at best (their FLOPs are counted from the
// config's Q and V_k settings).
//
// Usage: dia_bench_finetune [--lift] [--threads N] [--repeat R] [--lift-repeat R]
#include <stdlib.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "models/env.h"
#include "runtime/checkpoint/random_model.h"
#include "trainer/config/config.h"
#include "trainer/finetune/chunk_pool.h"
#include "trainer/finetune/finetune.h"
#include "trainer/nn/gemm.h"
#include "trainer/nn/networks.h"

namespace {

using namespace dia;
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

double load1() {
  double l[3] = {0, 0, 0};
  return getloadavg(l, 3) > 0 ? l[0] : -1.0;
}

// Linear weights (in x out summed over every layer) of a network: FLOPs/column = 2x this.
double weights(nn::Mlp<float>& m) {
  double w = 0;
  for (auto* l : m.linears()) w += static_cast<double>(l->W.size());
  return w;
}
double weights(nn::DiffusionMlp<float>& n) {
  return weights(n.mlp()) +
         static_cast<double>(n.time_mlp().fc1.W.size() + n.time_mlp().fc2.W.size());
}

// SGEMM rate (FLOP/s) of Y = W X with W 512x512 and X 512 x cols, on `threads` threads at
// once, each on its own matrices; best of 5 rounds of 10 products. Through the trainer's own
// product (trainer/nn/gemm.h: OpenBLAS in a DIA_OPENBLAS build, else Eigen), so the bound
// is the rate of the library the trainer uses.
double sgemm_rate(int threads, int cols) {
  finetune::ChunkPool pool(threads);
  struct Mats {
    nn::Mat<float> W, X, Y;
  };
  std::vector<Mats> m(static_cast<size_t>(threads));
  for (auto& x : m) {
    x.W = nn::Mat<float>::Random(512, 512);
    x.X = nn::Mat<float>::Random(512, cols);
    x.Y.resize(512, cols);
  }
  double best = 1e30;
  for (int round = 0; round < 5; ++round) {
    const auto t0 = Clock::now();
    auto task = [&](int i) {
      for (int r = 0; r < 10; ++r)
        nn::gemm_nn(m[static_cast<size_t>(i)].W, m[static_cast<size_t>(i)].X, m[static_cast<size_t>(i)].Y);
    };
    pool.run(threads, task);
    best = std::min(best, since(t0));
  }
  return threads * 10.0 * 2.0 * 512.0 * 512.0 * cols / best;
}

// One thread's env steps per second (random actions in [-1, 1], resets at episode ends).
double env_rate(const std::string& task, int steps) {
  auto env = models::make_env(task);
  env->reset(1);
  std::vector<float> a(static_cast<size_t>(env->action_dim()));
  uint64_t s = 7;
  const auto t0 = Clock::now();
  for (int i = 0; i < steps; ++i) {
    for (auto& v : a) {
      s = s * 6364136223846793005ull + 1442695040888963407ull;
      v = static_cast<float>(static_cast<double>(s >> 11) / 9007199254740992.0 * 2.0 - 1.0);
    }
    const auto r = env->step(a.data(), a.size());
    if (r.terminated || r.truncated) env->reset(static_cast<uint64_t>(i));
  }
  return steps / since(t0);
}

struct Run {
  finetune::IterationMetrics m;  // the last iteration, its stage times the minima over the measured ones
  int measured = 0;              // iterations the minima are over
  // What the bounds count per stage (rollout, advantages, update, critics), the rollout's
  // env time at the measured step rate, and the run's 2-thread SGEMM rate.
  double flops[4] = {0, 0, 0, 0};
  double env_s = 0;
  double rate2 = 0;
  // The update's share of the SGEMM rate, iteration by iteration against the rate measured
  // right before and right after that update (the better of the two): on a shared machine the
  // run's own rate (rate2, measured seconds away) moves by up to 40% (docs/TRAINER.md).
  std::vector<double> paired_share;
  // Stage i's bound (s) at an SGEMM rate: this run's own, or another run's to compare two
  // runs at one rate (their rates were measured at different moments of a shared machine).
  double bound(int i) const { return bound_at(i, rate2); }
  double bound_at(int i, double rate) const { return flops[i] / rate + (i == 0 ? env_s : 0.0); }
  double bound_sum() const { return bound_sum_at(rate2); }
  double bound_sum_at(double rate) const {
    return bound_at(0, rate) + bound_at(1, rate) + bound_at(2, rate) + bound_at(3, rate);
  }
  double t_sum() const { return m.t_rollout + m.t_advantage + m.t_update + m.t_critics; }
};

constexpr int kCols = 1563;  // the Avoid update's chunk width: 625 decisions x K_ft 10 / 4 chunks

Run run_one(const std::string& task, const std::string& config,
            const std::vector<std::string>& extra, int first_measured, int itrs, double env1) {
  // The SGEMM rate right before this run: the machine is shared and its load moves.
  const double rate_before = sgemm_rate(2, kCols);
  const std::string dir =
      (std::filesystem::temp_directory_path() / ("dia_bench_ft_" + task)).string();
  std::filesystem::remove_all(dir);
  std::vector<std::string> ov = {"train.n_train_itr=" + std::to_string(itrs), "train.val_freq=0",
                                 "train.save_model_freq=100000", "logdir=" + dir};
  ov.insert(ov.end(), extra.begin(), extra.end());
  auto c = config::Config::from_file(config, ov);
  const finetune::FinetuneConfig cfg = finetune::load_finetune_config(c);
  auto spec = *checkpoint::preset_spec(task);
  spec.denoising_steps = cfg.denoising_steps;
  spec.ft_denoising_steps = cfg.ft_denoising_steps;
  PolicyModel base = checkpoint::make_random_model(spec, 1);
  finetune::Finetuner ft(cfg, base, "");
  finetune::FinetuneOptions o;
  o.progress = false;
  o.plot = false;
  // Per iteration, the SGEMM rate as its advantages stage ends (the update begins next) and as
  // its update ends: both outside every stage's timer (t_total includes them: `seconds`).
  struct AroundUpdate {
    double before = 0, after = 0, seconds = 0;
  };
  std::vector<AroundUpdate> around;  // [iteration]
  o.on_stage = [&](finetune::Stage st, bool begin) {
    if (begin || (st != finetune::Stage::kAdvantages && st != finetune::Stage::kUpdate)) return;
    const auto t0 = Clock::now();
    if (st == finetune::Stage::kAdvantages) around.emplace_back();
    (st == finetune::Stage::kAdvantages ? around.back().before : around.back().after) = sgemm_rate(2, kCols);
    around.back().seconds += since(t0);
  };
  ft.run(o);
  Run r;
  r.m = ft.metrics().back();
  for (int i = first_measured; i < itrs; ++i) {
    const auto& mi = ft.metrics()[static_cast<size_t>(i)];
    r.m.t_rollout = std::min(r.m.t_rollout, mi.t_rollout);
    r.m.t_advantage = std::min(r.m.t_advantage, mi.t_advantage);
    r.m.t_update = std::min(r.m.t_update, mi.t_update);
    r.m.t_critics = std::min(r.m.t_critics, mi.t_critics);
    r.m.t_total = std::min(r.m.t_total, mi.t_total - around.at(static_cast<size_t>(i)).seconds);
  }
  r.measured = itrs - first_measured;
  std::filesystem::remove_all(dir);

  // FLOPs from the shapes.
  const Dimensions& d = base.dims;
  auto actor =
      nn::make_actor<float>(d, nn::NetworkConfig{{spec.mlp_dims.begin(), spec.mlp_dims.end()},
                                                 spec.time_dim,
                                                 spec.activation,
                                                 spec.residual_style});
  auto value = nn::make_value<float>(d, cfg.critic);
  auto qh = nn::make_q_head<float>(d, cfg.q_network);
  auto vk = nn::make_inner_value<float>(d, cfg.vk_network);
  const double Wa = weights(actor), Wv = weights(value), Wq = weights(qh), Wk = weights(vk);
  const double B = static_cast<double>(cfg.n_envs) * cfg.n_steps, Kf = cfg.ft_denoising_steps;
  const double K = cfg.denoising_steps;
  const double M = std::min<double>(cfg.decisions_per_minibatch(), B);
  const bool dia = cfg.uses_dia_critics();
  const double P =
      (cfg.inner_target == finetune::InnerTarget::kGaeReturn && !cfg.flat_gae) ? Kf + 1 : Kf;
  const double H = cfg.q_heads;
  const double env_steps = B * cfg.act_steps;
  // The better of the rates measured right before and right after the run: a momentary dip
  // of the shared machine must not make the bound look slack.
  const double rate_after = sgemm_rate(2, kCols);
  const double rate2 = std::max(rate_before, rate_after);
  std::printf("SGEMM 512x512x%d before / after this run: %.1f / %.1f GFLOP/s on 2 threads\n", kCols,
              rate_before / 1e9, rate_after / 1e9);
  r.rate2 = rate2;
  r.env_s = env_steps / (2 * env1);
  r.flops[0] = B * K * 2 * Wa;
  r.flops[1] = B * Kf * 2 * Wa + B * 2 * Wv + (dia ? H * B * 2 * Wq + B * P * 2 * Wk : 0);
  auto update_flops = [&](const finetune::IterationMetrics& mi) {
    const bool on = mi.itr >= cfg.n_critic_warmup_itr;
    return mi.minibatches * (M * Kf * (on ? 6 : 2) * Wa + M * 6 * Wv);
  };
  r.flops[2] = update_flops(r.m);
  for (int i = first_measured; i < itrs; ++i) {
    const auto& mi = ft.metrics()[static_cast<size_t>(i)];
    const AroundUpdate& a = around.at(static_cast<size_t>(i));
    const double rate = std::max(a.before, a.after);
    r.paired_share.push_back(update_flops(mi) / rate / mi.t_update);
  }
  if (dia) {
    const double qb = std::min<double>(cfg.q_batch_size, B);
    const double q_steps = cfg.q_update_epochs * std::max(1.0, std::floor(B / qb));
    const bool per_step = cfg.q_target_update == finetune::QTargetUpdate::kStep &&
                          cfg.q_target == finetune::QTarget::kTd0;
    const double q_flops =
        q_steps * H * qb * 6 * Wq + (per_step ? q_steps * H * qb * 2 * Wq : H * B * 2 * Wq);
    const double vk_flops =
        cfg.vk_update_epochs * std::max(1.0, std::floor(B / M)) * M * P * 6 * Wk;
    r.flops[3] = q_flops + vk_flops;
  }
  return r;
}

void print(const char* name, const Run& r) {
  const double t[4] = {r.m.t_rollout, r.m.t_advantage, r.m.t_update, r.m.t_critics};
  const char* names[4] = {"rollout", "advantages", "update", "critics"};
  std::printf("%s, min over iterations %d..%d (load %.2f after):\n", name, r.m.itr - r.measured + 1,
              r.m.itr, load1());
  std::printf("  %-11s %10s %10s %8s\n", "stage", "measured_s", "bound_s", "ratio");
  double tb = 0, tm = 0;
  for (int i = 0; i < 4; ++i) {
    if (t[i] < 1e-3 && r.bound(i) == 0) continue;  // a stage the method does not have
    std::printf("  %-11s %10.3f %10.3f %8.2f\n", names[i], t[i], r.bound(i),
                r.bound(i) > 0 ? t[i] / r.bound(i) : 0.0);
    tb += r.bound(i);
    tm += t[i];
  }
  std::printf("  %-11s %10.3f %10.3f %8.2f   (min t_total %.3f s)\n", "sum", tm, tb, tm / tb,
              r.m.t_total);
  if (r.bound(2) > 0 && r.m.t_update > 0) {
    std::printf("  update at %.0f%% of the 2-thread SGEMM rate", 100.0 * r.bound(2) / r.m.t_update);
    std::vector<double> sh = r.paired_share;
    std::sort(sh.begin(), sh.end());
    if (!sh.empty())
      std::printf("; against the rate right before and after each update: median %.0f%% (%.0f-%.0f%%, %zu iterations)",
                  50.0 * (sh[(sh.size() - 1) / 2] + sh[sh.size() / 2]), 100.0 * sh.front(), 100.0 * sh.back(), sh.size());
    std::printf("\n");
  }
}

}  // namespace

int main(int argc, char** argv) {
  bool lift = false;
  int threads = 2, repeat = 3, lift_repeat = 1;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--lift")) {
      lift = true;
    } else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) {
      threads = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--repeat") && i + 1 < argc) {
      repeat = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--lift-repeat") && i + 1 < argc) {
      lift_repeat = std::atoi(argv[++i]);
    } else {
      std::fprintf(stderr, "usage: %s [--lift] [--threads N] [--repeat R] [--lift-repeat R]\n", argv[0]);
      return 2;
    }
  }
  if (threads < 1 || threads > 64 || repeat < 1 || repeat > 100 || lift_repeat < 1 || lift_repeat > 100) {
    std::fprintf(stderr, "%s: --threads must be in [1, 64], --repeat and --lift-repeat in [1, 100]\n", argv[0]);
    return 2;
  }
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // each line as it is measured (Lift takes minutes)
  const std::string src = DIA_SOURCE_DIR;
  std::printf("dia_bench_finetune: load %.2f at start, train.n_threads %d\n", load1(), threads);
  std::printf("trainer's matrix products: %s\n", nn::blas::describe().c_str());
  const double r1 = sgemm_rate(1, kCols), r2 = sgemm_rate(2, kCols);
  std::printf("SGEMM 512x512x%d: %.1f GFLOP/s on 1 thread, %.1f GFLOP/s on 2 (x%.2f)\n", kCols,
              r1 / 1e9, r2 / 1e9, r2 / r1);
  const std::vector<std::string> tasks =
      lift ? std::vector<std::string>{"avoid", "lift"} : std::vector<std::string>{"avoid"};
  for (const auto& task : tasks) {
    const double e1 = env_rate(task, task == "lift" ? 5000 : 50000);
    std::printf("%s env: %.0f steps/s on 1 thread\n", task.c_str(), e1);
    const std::string dir = src + "/configs/" + (task == "avoid" ? "avoid_m1" : "lift");
    const std::vector<std::string> thr = {"train.n_threads=" + std::to_string(threads),
                                          "env.n_threads=" + std::to_string(threads)};
    // Iterations 1..R, after iteration 0 (Avoid's first trains only the critics, N_warm 1;
    // the workspaces are sized there). Lift trains its actor from iteration 0.
    std::vector<std::string> ex = thr;
    const int first = 1;
    const int itrs = 1 + (task == "avoid" ? repeat : lift_repeat);
    if (task == "lift") ex.push_back("train.n_critic_warmup_itr=0");
    const Run dppo = run_one(task, dir + "/ft_dppo.yaml", ex, first, itrs, e1);
    print((task + " DPPO").c_str(), dppo);
    const Run dia = run_one(task, dir + "/ft_dia.yaml", ex, first, itrs, e1);
    print((task + " DIA").c_str(), dia);
    std::printf("%s DIA / DPPO iteration time: %.2f measured (stage sums %.3f / %.3f s), "
                "%.2f at the bound (%.3f / %.3f s, both at DPPO's SGEMM rate)\n\n",
                task.c_str(), dia.t_sum() / dppo.t_sum(), dia.t_sum(), dppo.t_sum(),
                dia.bound_sum_at(dppo.rate2) / dppo.bound_sum(), dia.bound_sum_at(dppo.rate2),
                dppo.bound_sum());
  }
  return 0;
}
