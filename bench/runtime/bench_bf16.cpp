// bf16 weights against float32 (issue 13 item 3; docs/RUNTIME.md "bf16 weights"), all in
// one run so every figure is a ratio to float32 measured alongside it:
//   * action error: max and RMS |a_bf16 - a_fp32| over N observations (default 10000),
//     deterministic sampling (SessionOptions::deterministic, fixed seed), normalised action
//     units (x_n in [-1, 1]); the observations are uniform in the checkpoint's
//     normalisation box [obs_min, obs_max], from a fixed mt19937 seed, so the run is
//     reproducible. Both bf16 arithmetics: the emulated one (avx512 path: bf16 weights,
//     float activations) and the avx512bf16 one (VDPBF16PS, activations rounded too).
//   * time of one act at batch 1 (and per chain at batch 50), thread-CPU medians with the
//     modes interleaved in rounds, and the ratio bf16 / fp32.
//
//   dia_bench_bf16 [--config avoid|lift|square|one-leg]... [--checkpoint FILE]...
//                  [--observations N] [--seconds S] [--save FILE]
//
// --checkpoint adds a real checkpoint (e.g. a fine-tuned Avoid policy) to the random-weight
// configs (default: avoid and lift). --save writes "config mode b1_cpu_us b50_cpu_us" lines
// for bench/runtime/combined_bench.sh. Timing assertions live nowhere; this only reports.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "bench/runtime/bench_clock.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "runtime/isa.h"
#include "runtime/policy.h"

namespace {

using dia::WeightFormat;
using dia::bench::thread_cpu;
using dia::bench::wall;
using dia::kernels::Isa;

constexpr int kBatch = 50;
constexpr int kRounds = 5;

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct Mode {
  std::string name;  // "fp32", "bf16 (avx512, emulated)", ...
  Isa isa;
  WeightFormat weights;
  std::unique_ptr<dia::Policy> policy;
  std::unique_ptr<dia::Session> s1, s50;
  std::vector<double> b1, b50;
};

std::unique_ptr<dia::Policy> make(const dia::PolicyModel& m, Isa isa) {
  std::string err;
  dia::Status st;
  auto p = dia::Policy::create(m, &err, &st, isa);
  if (!p) {
    std::fprintf(stderr, "policy on %s: %s\n", dia::kernels::isa_name(isa), err.c_str());
    std::exit(1);
  }
  return p;
}

// Deterministic actions (normalised units) of n observations, batch by batch.
std::vector<float> actions(const dia::Policy& p, WeightFormat w, const std::vector<float>& obs,
                           size_t n) {
  dia::SessionOptions o;
  o.seed = 2024;
  o.deterministic = true;
  o.max_batch = 100;
  o.weights = w;
  dia::Session s(p, o);
  const size_t O = size_t(p.obs_size()), A = size_t(p.action_size());
  std::vector<float> raw(n * A), out(n * A);
  for (size_t i = 0; i < n; i += 100) {
    const size_t b = std::min<size_t>(100, n - i);
    if (s.act_batch(b, obs.data() + i * O, raw.data() + i * A, nullptr) != dia::Status::kOk) {
      std::fprintf(stderr, "act_batch failed\n");
      std::exit(1);
    }
  }
  p.normalize_action(n, raw.data(), out.data());
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 1.0;
  size_t nobs = 10000;
  std::vector<std::string> configs, files;
  std::string save;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--seconds")
      seconds = std::atof(next().c_str());
    else if (a == "--config")
      configs.push_back(next());
    else if (a == "--checkpoint")
      files.push_back(next());
    else if (a == "--observations")
      nobs = size_t(std::atol(next().c_str()));
    else if (a == "--save")
      save = next();
    else {
      std::fprintf(stderr, "unknown argument %s (see the header of bench/runtime/bench_bf16.cpp)\n",
                   a.c_str());
      return 2;
    }
  }
  if (configs.empty() && files.empty()) configs = {"avoid", "lift"};
  if (!(seconds > 0) || nobs < 1) {
    std::fprintf(stderr, "--seconds must be > 0 and --observations >= 1\n");
    return 2;
  }
  const bool has_dp = dia::kernels::isa_supported(Isa::kAvx512Bf16);
  const Isa emu = dia::kernels::isa_supported(Isa::kAvx512) ? Isa::kAvx512
                  : dia::kernels::isa_supported(Isa::kAvx2) ? Isa::kAvx2
                                                            : Isa::kGeneric;
  std::printf(
      "bf16 vs fp32: best path %s; error over %zu observations (deterministic, seed 2024); "
      "%.2f s per mode and batch size, %d rounds\n",
      dia::kernels::isa_name(dia::kernels::best_isa()), nobs, seconds, kRounds);

  struct Named {
    std::string name;
    dia::PolicyModel model;
  };
  std::vector<Named> models;
  for (const std::string& c : configs) {
    const auto spec = dia::checkpoint::preset_spec(c);
    if (!spec) {
      std::fprintf(stderr, "unknown config %s\n", c.c_str());
      return 2;
    }
    models.push_back({c + " (random)", dia::checkpoint::make_random_model(*spec, 1)});
  }
  for (const std::string& f : files) {
    Named n{f, {}};
    std::string err;
    if (!dia::checkpoint::read_file(f, &n.model, &err)) {
      std::fprintf(stderr, "%s: %s\n", f.c_str(), err.c_str());
      return 1;
    }
    if (dia::checkpoint::actor_weights_bf16(n.model)) {
      std::fprintf(stderr, "%s: already bf16; pass the float32 checkpoint\n", f.c_str());
      return 2;
    }
    models.push_back(std::move(n));
  }

  std::ofstream saved;
  if (!save.empty()) saved.open(save);
  std::printf("\n%-34s %-26s %10s %10s | %9s %7s | %11s %7s\n", "checkpoint", "mode", "max err",
              "rms err", "b1 cpu us", "vs fp32", "b50 us/ch", "vs fp32");
  for (const Named& nm : models) {
    std::vector<Mode> modes;
    const Isa fp_isa = has_dp ? Isa::kAvx512Bf16 : emu;  // fp32 kernels: same bits on every path
    modes.push_back({"fp32 (" + std::string(dia::kernels::isa_name(fp_isa)) + ")",
                     fp_isa,
                     WeightFormat::kFp32,
                     nullptr,
                     nullptr,
                     nullptr,
                     {},
                     {}});
    modes.push_back({"bf16 emulated (" + std::string(dia::kernels::isa_name(emu)) + ")",
                     emu,
                     WeightFormat::kBf16,
                     nullptr,
                     nullptr,
                     nullptr,
                     {},
                     {}});
    if (has_dp)
      modes.push_back({"bf16 dpbf16 (avx512bf16)",
                       Isa::kAvx512Bf16,
                       WeightFormat::kBf16,
                       nullptr,
                       nullptr,
                       nullptr,
                       {},
                       {}});
    for (Mode& m : modes) {
      m.policy = make(nm.model, m.isa);
      dia::SessionOptions o;
      o.seed = 1;
      o.deterministic = false;
      o.weights = m.weights;
      m.s1 = std::make_unique<dia::Session>(*m.policy, o);
      o.max_batch = kBatch;
      m.s50 = std::make_unique<dia::Session>(*m.policy, o);
    }
    const dia::Policy& p0 = *modes[0].policy;
    const size_t O = size_t(p0.obs_size()), A = size_t(p0.action_size());
    const size_t Do = size_t(p0.obs_dim());
    // Observations uniform in the normalisation box.
    std::vector<float> obs(nobs * O);
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    const auto& nz = nm.model.normalization;
    for (size_t i = 0; i < obs.size(); ++i) {
      const size_t d = i % Do;
      obs[i] = nz.obs_min[d] + u(rng) * (nz.obs_max[d] - nz.obs_min[d]);
    }
    const std::vector<float> ref = actions(p0, WeightFormat::kFp32, obs, nobs);
    std::vector<double> mx(modes.size(), 0), rms(modes.size(), 0);
    for (size_t k = 1; k < modes.size(); ++k) {
      const std::vector<float> got = actions(*modes[k].policy, modes[k].weights, obs, nobs);
      double sq = 0;
      for (size_t i = 0; i < got.size(); ++i) {
        const double d = std::fabs(double(got[i]) - double(ref[i]));
        mx[k] = std::max(mx[k], d);
        sq += d * d;
      }
      rms[k] = std::sqrt(sq / double(got.size()));
    }
    // Timing: rounds of a slice per mode and batch size.
    std::vector<float> tobs(size_t(kBatch) * O), act(size_t(kBatch) * A);
    std::copy(obs.begin(), obs.begin() + std::min(obs.size(), tobs.size()), tobs.begin());
    const double slice = seconds / kRounds;
    for (int r = 0; r < kRounds; ++r)
      for (Mode& m : modes)
        for (int batch : {1, kBatch}) {
          const double end = wall() + slice;
          do {
            const double c0 = thread_cpu();
            const dia::Status st = batch == 1
                                       ? m.s1->act(tobs.data(), act.data())
                                       : m.s50->act_batch(kBatch, tobs.data(), act.data(), nullptr);
            const double dc = thread_cpu() - c0;
            if (st != dia::Status::kOk) {
              std::fprintf(stderr, "act failed\n");
              return 1;
            }
            (batch == 1 ? m.b1 : m.b50).push_back(dc);
          } while (wall() < end);
        }
    const double f1 = median(modes[0].b1), f50 = median(modes[0].b50) / kBatch;
    for (size_t k = 0; k < modes.size(); ++k) {
      const double t1 = median(modes[k].b1), t50 = median(modes[k].b50) / kBatch;
      char e1[32] = "-", e2[32] = "-";
      if (k > 0) {
        std::snprintf(e1, sizeof e1, "%.3g", mx[k]);
        std::snprintf(e2, sizeof e2, "%.3g", rms[k]);
      }
      std::printf("%-34s %-26s %10s %10s | %9.1f %7.3f | %11.2f %7.3f\n",
                  nm.name.substr(0, 34).c_str(), modes[k].name.c_str(), e1, e2, t1 * 1e6, t1 / f1,
                  t50 * 1e6, t50 / f50);
      if (saved) {
        std::string key = nm.name.substr(0, nm.name.find(' '));
        const char* mode = k == 0                             ? "fp32"
                           : modes[k].isa == Isa::kAvx512Bf16 ? "bf16dp"
                                                              : "bf16emu";
        saved << key << ' ' << mode << ' ' << t1 * 1e6 << ' ' << t50 * 1e6 << '\n';
      }
    }
  }
  std::printf(
      "errors: normalised action units, |bf16 - fp32| over every action element of every "
      "observation; vs fp32: the mode's median thread-CPU time over fp32's, same run.\n");
  return 0;
}
