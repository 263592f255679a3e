// Kernel-path benchmark (issue 13 item 1): the time of one act for every kernel path this
// CPU runs, forced in the same process (dia::Policy::create with an explicit
// dia::kernels::Isa, which is what DIA_ISA selects), on the Avoid and Lift shapes at batch
// 1 and batch 50, with the ratio against the AVX2 path measured in the same run.
//
//   dia_bench_isa [--seconds S] [--config avoid|lift|square|one-leg]... [--label NAME]
//                 [--isa avx512|avx2|generic]... [--save FILE] [--against FILE]
//
// Paths are interleaved in rounds (a slice of each in turn) so that a change of machine
// load hits them alike; reported figures are medians over every call of a path. "cpu" is
// the thread's CPU time (preemption excluded; the measure), "wall" the elapsed time.
// --isa limits the run to the named paths (default: every path this CPU runs; the "vs
// avx2" column needs avx2 among them).
// --save writes "config isa b1_cpu_us b50_cpu_us_per_chain" lines, and --against reads
// such a file from another build (e.g. -DDIA_NATIVE=ON) and prints this run's paths over
// its figures: e.g. the default build's avx512 path against the native build's. The
// build's own compile flags do not matter for the paths (each is compiled with its own
// instruction set, runtime/CMakeLists.txt); the label says which build printed a table.
// Timing assertions live nowhere; this program only reports.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "runtime/checkpoint/random_model.h"
#include "runtime/isa.h"
#include "bench/runtime/bench_clock.h"
#include "runtime/policy.h"

namespace {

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

struct PathRun {
  Isa isa;
  std::unique_ptr<dia::Policy> policy;
  std::unique_ptr<dia::Session> s1, s50;
  std::vector<double> b1_cpu, b1_wall, b50_cpu, b50_wall;  // per call
};

struct Row {
  double b1_cpu = 0, b1_wall = 0, b50_cpu = 0, b50_wall = 0;  // us; b50 per chain
};

std::map<std::string, Row> load_rows(const std::string& path) {
  std::map<std::string, Row> rows;
  std::ifstream in(path);
  if (!in) {
    std::fprintf(stderr, "--against: cannot read %s\n", path.c_str());
    std::exit(2);
  }
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string config, isa;
    Row r;
    if (ls >> config >> isa >> r.b1_cpu >> r.b50_cpu) rows[config + " " + isa] = r;
  }
  return rows;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 1.0;
  std::vector<std::string> names;
  std::string label = "this build", save, against;
  std::vector<std::string> only;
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
      names.push_back(next());
    else if (a == "--label")
      label = next();
    else if (a == "--save")
      save = next();
    else if (a == "--against")
      against = next();
    else if (a == "--isa")
      only.push_back(next());
    else {
      std::fprintf(stderr, "unknown argument %s (see the header of bench/runtime/bench_isa.cpp)\n",
                   a.c_str());
      return 2;
    }
  }
  if (names.empty()) names = {"avoid", "lift"};
  if (!(seconds > 0)) {
    std::fprintf(stderr, "--seconds must be > 0\n");
    return 2;
  }

  std::vector<Isa> isas;
  for (Isa i : {Isa::kAvx2, Isa::kAvx512, Isa::kGeneric})
    if (dia::kernels::isa_supported(i) &&
        (only.empty() ||
         std::find(only.begin(), only.end(), dia::kernels::isa_name(i)) != only.end()))
      isas.push_back(i);
  for (const std::string& o : only) {
    Isa parsed;
    std::string err;
    if (dia::kernels::parse_isa(o.c_str(), &parsed, &err) != dia::kernels::IsaChoice::kOk) {
      std::fprintf(stderr, "--isa: %s\n", err.c_str());
      return 2;
    }
  }
  std::printf(
      "kernel paths (%s): best on this CPU = %s; %.2f s per path and batch size, %d rounds\n",
      label.c_str(), dia::kernels::isa_name(dia::kernels::best_isa()), seconds, kRounds);

  std::map<std::string, Row> results;
  std::vector<std::string> order;
  for (const std::string& name : names) {
    const auto spec = dia::checkpoint::preset_spec(name);
    if (!spec) {
      std::fprintf(stderr, "unknown config %s\n", name.c_str());
      return 2;
    }
    const dia::PolicyModel model = dia::checkpoint::make_random_model(*spec, 1);
    std::vector<PathRun> runs;
    for (Isa isa : isas) {
      PathRun r;
      r.isa = isa;
      std::string err;
      dia::Status st;
      r.policy = dia::Policy::create(model, &err, &st, isa);
      if (!r.policy) {
        std::fprintf(stderr, "%s on %s: %s\n", name.c_str(), dia::kernels::isa_name(isa),
                     err.c_str());
        return 1;
      }
      r.s1 = std::make_unique<dia::Session>(*r.policy, dia::SessionOptions{1, false, 1});
      r.s50 = std::make_unique<dia::Session>(*r.policy, dia::SessionOptions{1, false, kBatch});
      runs.push_back(std::move(r));
    }
    const size_t O = size_t(runs[0].policy->obs_size()), A = size_t(runs[0].policy->action_size());
    std::vector<float> obs(size_t(kBatch) * O), act(size_t(kBatch) * A);
    for (size_t i = 0; i < obs.size(); ++i) obs[i] = float((i * 37 % 101) / 50.0 - 1.0);
    const double slice = seconds / kRounds;
    for (int round = 0; round < kRounds; ++round)
      for (PathRun& r : runs)
        for (int batch : {1, kBatch}) {
          const double end = wall() + slice;
          do {  // at least one call per slice (the generic path at batch 50 takes ~1 s)
            const double c0 = thread_cpu(), w0 = wall();
            const dia::Status st = batch == 1
                                       ? r.s1->act(obs.data(), act.data())
                                       : r.s50->act_batch(kBatch, obs.data(), act.data(), nullptr);
            const double dc = thread_cpu() - c0, dw = wall() - w0;
            if (st != dia::Status::kOk) {
              std::fprintf(stderr, "act failed\n");
              return 1;
            }
            (batch == 1 ? r.b1_cpu : r.b50_cpu).push_back(dc);
            (batch == 1 ? r.b1_wall : r.b50_wall).push_back(dw);
          } while (wall() < end);
        }
    for (PathRun& r : runs) {
      Row row;
      row.b1_cpu = median(r.b1_cpu) * 1e6;
      row.b1_wall = median(r.b1_wall) * 1e6;
      row.b50_cpu = median(r.b50_cpu) * 1e6 / kBatch;
      row.b50_wall = median(r.b50_wall) * 1e6 / kBatch;
      const std::string key = name + " " + dia::kernels::isa_name(r.isa);
      results[key] = row;
      order.push_back(key);
    }
  }

  std::printf("\n%-14s %11s %11s %9s | %13s %13s %9s\n", "config path", "b1 cpu us", "b1 wall us",
              "vs avx2", "b50 cpu us/ch", "b50 wall us/ch", "vs avx2");
  for (const std::string& key : order) {
    const Row& r = results[key];
    const Row& ref = results[key.substr(0, key.find(' ')) + " avx2"];
    auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
    std::printf("%-14s %11.1f %11.1f %9.3f | %13.2f %13.2f %9.3f\n", key.c_str(), r.b1_cpu,
                r.b1_wall, ratio(r.b1_cpu, ref.b1_cpu), r.b50_cpu, r.b50_wall,
                ratio(r.b50_cpu, ref.b50_cpu));
  }
  std::printf(
      "vs avx2: the path's median thread-CPU time over the avx2 path's, same run (< 1 = "
      "faster).\n");

  if (!save.empty()) {
    std::ofstream out(save);
    for (const std::string& key : order)
      out << key << ' ' << results[key].b1_cpu << ' ' << results[key].b50_cpu << '\n';
    if (!out) {
      std::fprintf(stderr, "--save: cannot write %s\n", save.c_str());
      return 1;
    }
  }
  if (!against.empty()) {
    const auto other = load_rows(against);
    std::printf("\nagainst %s (thread-CPU medians; ratio = %s / file):\n", against.c_str(),
                label.c_str());
    std::printf("%-14s %11s %11s %9s | %13s %13s %9s\n", "config path", "b1 us", "file b1 us",
                "ratio", "b50 us/ch", "file b50", "ratio");
    for (const std::string& key : order) {
      auto it = other.find(key);
      if (it == other.end()) continue;
      const Row& r = results[key];
      std::printf("%-14s %11.1f %11.1f %9.3f | %13.2f %13.2f %9.3f\n", key.c_str(), r.b1_cpu,
                  it->second.b1_cpu, r.b1_cpu / it->second.b1_cpu, r.b50_cpu, it->second.b50_cpu,
                  r.b50_cpu / it->second.b50_cpu);
    }
  }
  return 0;
}
