// Batch-split benchmark (issue 13 item 2): wall time of one act_batch call at batch 50 with
// SessionOptions::threads = 1 (the reference) and each other thread count, measured in the
// same run, interleaved call by call so that both see the same machine load.
//
//   dia_bench_batch_threads [--seconds S] [--batch N] [--threads 1,2] [--config avoid,lift]
//
// Configurations: runtime/checkpoint/random_model.h presets (the paper's shapes with
// random weights; the timing depends on shapes only), or --checkpoint F.dia. For each it
// makes one session per thread count (exploring sampling, max_batch N) and runs rounds of
// one call per session for S seconds (default 2), then prints per thread count the median
// and p90 wall time of a call, the median process CPU time of a call (all threads: what
// the split costs in total), and ratio = median wall / median wall of threads = 1 (below 1
// is a speed-up; 0.5 is the ideal on two idle cores). It also checks that every session
// returned the same bits as threads = 1 (the split's guarantee) and prints the load
// average before and after. Timing assertions live nowhere; this program only reports.
#include <stdlib.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "bench/runtime/bench_clock.h"
#include "runtime/policy.h"

namespace {

using dia::bench::process_cpu;
using dia::bench::wall;

double pct(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(q * double(v.size() - 1) + 0.5))];
}
std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}
void print_load(const char* when) {
  double l[3] = {0, 0, 0};
  if (getloadavg(l, 3) == 3)
    std::printf("load average %s: %.2f %.2f %.2f\n", when, l[0], l[1], l[2]);
}

int usage(const char* argv0) {
  std::fprintf(stderr,
               "usage: %s [--seconds S] [--batch N] [--threads 1,2,...] [--config avoid,lift,...] "
               "[--checkpoint F.dia]\n",
               argv0);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 2.0;
  int batch = 50;
  std::vector<int> threads = {1, 2};
  std::vector<std::string> names = {"avoid", "lift"};
  std::string checkpoint_path;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return usage(argv[0]);
    const std::string v = argv[++i];
    if (a == "--seconds") {
      seconds = std::atof(v.c_str());
    } else if (a == "--batch") {
      batch = std::atoi(v.c_str());
    } else if (a == "--threads") {
      threads.clear();
      for (const std::string& t : split_list(v)) threads.push_back(std::atoi(t.c_str()));
    } else if (a == "--config") {
      names = split_list(v);
    } else if (a == "--checkpoint") {
      checkpoint_path = v;
      names = {v};
    } else {
      return usage(argv[0]);
    }
  }
  if (seconds <= 0 || batch < 1 || threads.empty() || threads[0] != 1) {
    std::fprintf(
        stderr,
        "--seconds > 0, --batch >= 1, and the thread list must start with 1 (the reference)\n");
    return 2;
  }
  std::printf("batch split: act_batch at batch %d, %u hardware threads, %.1f s per configuration\n",
              batch, std::thread::hardware_concurrency(), seconds);
  print_load("before");
  bool all_same = true;
  for (const std::string& name : names) {
    dia::PolicyModel model;
    if (!checkpoint_path.empty()) {
      std::string err;
      if (!dia::checkpoint::read_file(checkpoint_path, &model, &err)) {
        std::fprintf(stderr, "%s: %s\n", checkpoint_path.c_str(), err.c_str());
        return 1;
      }
    } else {
      const auto spec = dia::checkpoint::preset_spec(name);
      if (!spec) {
        std::fprintf(stderr, "unknown configuration '%s'\n", name.c_str());
        return 2;
      }
      model = dia::checkpoint::make_random_model(*spec, 1);
    }
    std::string err;
    const std::unique_ptr<dia::Policy> policy = dia::Policy::create(std::move(model), &err);
    if (!policy) {
      std::fprintf(stderr, "%s: %s\n", name.c_str(), err.c_str());
      return 1;
    }
    const size_t n = size_t(batch), O = size_t(policy->obs_size()),
                 A = size_t(policy->action_size());
    std::vector<float> obs(n * O);
    for (size_t i = 0; i < obs.size(); ++i) obs[i] = float((i * 37 % 101) / 50.0 - 1.0);
    std::vector<std::unique_ptr<dia::Session>> sessions;
    for (int t : threads) {
      dia::SessionOptions o;
      o.seed = 3;
      o.deterministic = false;
      o.max_batch = batch;
      o.threads = t;
      sessions.push_back(std::make_unique<dia::Session>(*policy, o));
    }
    std::vector<std::vector<float>> out(threads.size(), std::vector<float>(n * A));
    std::vector<std::vector<double>> w(threads.size()), c(threads.size());
    for (auto& s : sessions) s->act_batch(n, obs.data(), out[0].data(), nullptr);  // warm-up
    const double end = wall() + seconds;
    while (wall() < end) {
      for (size_t k = 0; k < sessions.size(); ++k) {
        const double c0 = process_cpu(), w0 = wall();
        if (sessions[k]->act_batch(n, obs.data(), out[k].data(), nullptr) != dia::Status::kOk) {
          std::fprintf(stderr, "act_batch failed\n");
          return 1;
        }
        w[k].push_back(wall() - w0);
        c[k].push_back(process_cpu() - c0);
      }
      for (size_t k = 1; k < sessions.size(); ++k)
        all_same &= std::memcmp(out[k].data(), out[0].data(), sizeof(float) * n * A) == 0;
    }
    const double ref = pct(w[0], 0.5);
    std::printf(
        "\n%s (%zu rounds)\n  threads   wall p50 ms   wall p90 ms   cpu p50 ms   per chain us   "
        "ratio\n",
        name.c_str(), w[0].size());
    for (size_t k = 0; k < sessions.size(); ++k) {
      const double p50 = pct(w[k], 0.5);
      std::printf("  %7d   %11.3f   %11.3f   %10.3f   %12.1f   %5.3f\n", threads[k], 1e3 * p50,
                  1e3 * pct(w[k], 0.9), 1e3 * pct(c[k], 0.5), 1e6 * p50 / double(n), p50 / ref);
    }
  }
  std::printf("\nbit-identical to threads = 1: %s\n", all_same ? "yes" : "NO");
  print_load("after");
  return all_same ? 0 : 1;
}
