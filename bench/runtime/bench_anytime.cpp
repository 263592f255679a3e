// Anytime-act benchmark (issue 13 item 4): the cost of each piece of a chain cut into
// act_begin / act_step(1) x K / act_end, per configuration, so that a fixed-rate loop can
// size its per-tick budget (steps per tick = floor((budget - begin - end) / worst step)).
//
//   dia_bench_anytime [--seconds S] [--config avoid|lift|square|one-leg] [--checkpoint F.dia]
//
// Configurations: the runtime bench's four (runtime/checkpoint/random_model.h presets, the
// paper's shapes with random weights; the timing depends on shapes only), or a checkpoint
// file. For each it runs chains for S seconds (default 2) and prints, in microseconds, the
// median, p99 and maximum of one denoising step (wall clock and thread CPU time), the
// largest act_begin and act_end, and, against the reference measured in the same run (a
// whole dia::Session::act chain), the median CPU time of a chain cut into K act_step(1)
// calls: ratio = split / act, near 1 when cutting a chain costs nothing. The wall-clock
// maximum includes any preemption (the machine's load shows there); the thread CPU maximum
// does not. Timing assertions live nowhere; this program only reports.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <string>
#include <vector>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "runtime/isa.h"
#include "runtime/kernels.h"
#include "bench/runtime/bench_clock.h"
#include "runtime/policy.h"

namespace {

using dia::bench::thread_cpu;
using dia::bench::wall;

struct Sample {
  std::vector<double> wall, cpu;
  void reserve(size_t n) {
    wall.reserve(n);
    cpu.reserve(n);
  }
};
double pct(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(q * double(v.size() - 1) + 0.5))];
}
double vmax(const std::vector<double>& v) {
  return v.empty() ? 0 : *std::max_element(v.begin(), v.end());
}

template <class F>
void timed(Sample& s, F&& f) {
  const double c0 = thread_cpu(), w0 = wall();
  f();
  const double w1 = wall(), c1 = thread_cpu();
  if (s.wall.size() < s.wall.capacity()) {
    s.wall.push_back(w1 - w0);
    s.cpu.push_back(c1 - c0);
  }
}

int run(const std::string& name, dia::PolicyModel model, double seconds) {
  std::string err;
  auto policy = dia::Policy::create(std::move(model), &err);
  if (!policy) {
    std::fprintf(stderr, "dia_bench_anytime: %s: %s\n", name.c_str(), err.c_str());
    return 1;
  }
  const int K = policy->denoising_steps();
  dia::Session s(*policy, {1, false, 1});  // exploring: every step draws noise (the worst case)
  std::vector<float> obs(size_t(policy->obs_size()), 0.25f), act(size_t(policy->action_size()));
  Sample begin, step, end, chain, split;
  const size_t cap = 1 << 20;
  for (Sample* x : {&begin, &step, &end, &chain, &split}) x->reserve(cap);
  // Each round: a chain with every piece timed (the per-step figures), a chain cut into K
  // act_step(1) calls timed as a whole (what cutting costs, without the per-piece clock
  // reads), and a plain act chain (the reference), so all three see the same machine state.
  for (int warm = 0; warm < 3; ++warm) s.act(obs.data(), act.data());
  const double t_end = wall() + seconds;
  int chains = 0;
  bool ok = true;
  while (wall() < t_end || chains < 5) {
    timed(begin, [&] { ok &= s.act_begin(obs.data()) == dia::Status::kOk; });
    bool done = false;
    while (!done) timed(step, [&] { ok &= s.act_step(1, &done) == dia::Status::kOk; });
    timed(end, [&] { ok &= s.act_end(act.data(), nullptr) == dia::Status::kOk; });
    timed(split, [&] {
      ok &= s.act_begin(obs.data()) == dia::Status::kOk;
      bool d = false;
      while (!d) ok &= s.act_step(1, &d) == dia::Status::kOk;
      ok &= s.act_end(act.data(), nullptr) == dia::Status::kOk;
    });
    timed(chain, [&] { ok &= s.act(obs.data(), act.data()) == dia::Status::kOk; });
    ++chains;
  }
  if (!ok) {
    std::fprintf(stderr, "dia_bench_anytime: %s: an act call failed\n", name.c_str());
    return 1;
  }
  const double us = 1e6;
  std::printf(
      "%-9s %4d %6d | %8.1f %8.1f %9.1f | %8.1f %8.1f %8.1f | %8.1f %8.1f | %9.1f %9.1f | %6.3f\n",
      name.c_str(), K, chains, pct(step.wall, 0.5) * us, pct(step.wall, 0.99) * us,
      vmax(step.wall) * us, pct(step.cpu, 0.5) * us, pct(step.cpu, 0.99) * us, vmax(step.cpu) * us,
      vmax(begin.cpu) * us, vmax(end.cpu) * us, pct(chain.cpu, 0.5) * us, pct(split.cpu, 0.5) * us,
      pct(split.cpu, 0.5) / pct(chain.cpu, 0.5));
  std::fflush(stdout);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 2.0;
  std::string only, checkpoint;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--seconds" && i + 1 < argc) {
      seconds = std::strtod(argv[++i], nullptr);
      if (!(seconds > 0)) {
        std::fprintf(stderr, "dia_bench_anytime: --seconds must be > 0\n");
        return 2;
      }
    } else if (a == "--config" && i + 1 < argc) {
      only = argv[++i];
    } else if (a == "--checkpoint" && i + 1 < argc) {
      checkpoint = argv[++i];
    } else {
      std::fprintf(stderr,
                   "usage: dia_bench_anytime [--seconds S] [--config avoid|lift|square|one-leg] "
                   "[--checkpoint F.dia]\n");
      return 2;
    }
  }
  dia::kernels::Isa isa = dia::kernels::best_isa();
  dia::kernels::isa_from_environment(&isa, nullptr);  // the path Policy::create picks
  std::printf(
      "kernel path %s (%d SIMD lanes per vector); times in us; exploring sampling, batch 1, %.1f s per config\n",
      dia::kernels::isa_name(isa), dia::kernels::kernel_set(isa).lanes, seconds);
  std::printf("%-9s %4s %6s | %8s %8s %9s | %8s %8s %8s | %8s %8s | %9s %9s | %6s\n", "config", "K",
              "chains", "step p50", "step p99", "step max", "cpu p50", "cpu p99", "cpu max",
              "begin cm", "end cm", "act cpu", "split cpu", "ratio");
  int rc = 0;
  if (!checkpoint.empty()) {
    dia::PolicyModel m;
    std::string err;
    if (!dia::checkpoint::read_file(checkpoint, &m, &err)) {
      std::fprintf(stderr, "dia_bench_anytime: %s\n", err.c_str());
      return 1;
    }
    return run(checkpoint, std::move(m), seconds);
  }
  for (const char* name : {"avoid", "lift", "square", "one-leg"}) {
    if (!only.empty() && only != name) continue;
    const auto spec = dia::checkpoint::preset_spec(name);
    rc |= run(name, dia::checkpoint::make_random_model(*spec, 1), seconds);
  }
  std::printf(
      "step = one act_step(1) (one network evaluation + the DDPM update): wall clock, then thread "
      "CPU "
      "time;\nbegin cm / end cm = the largest thread CPU time of act_begin (normalise, observation "
      "terms, initial noise) / act_end (clip, un-normalise, finite check);\nact cpu / split cpu = "
      "median thread CPU time of a whole Session::act chain / of begin + K x act_step(1) + end "
      "timed "
      "as one, same run; ratio = split / act.\n");
  return rc;
}
