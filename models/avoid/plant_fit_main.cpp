// dia_avoid_plant_fit: fits the tracking plant's (omega, zeta, v_max) to D3IL's tracking
// statistics (TASKS.md) on the scripted demonstrations, by grid search, and prints the
// statistics of both plants (models/README.md "The tracking plant" records a run).
// Usage: dia_avoid_plant_fit [episodes per variant, default 8] [seed, default 0] [variants, default
// m1]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "models/avoid/avoid_demos.h"
#include "models/avoid/avoid_tracking.h"

using namespace dia::models;

namespace {
// The largest relative deviation from D3IL's four figures (minimax: the test asks each
// to be within 30%).
double loss(const avoid::TrackingStats& s) {
  auto l = [](double v, double target) { return std::fabs(v / target - 1.0); };
  return std::max({l(s.median_error, avoid::kD3ilMedianError), l(s.p95_error, avoid::kD3ilP95Error),
                   l(s.lag_steps, avoid::kD3ilLagSteps),
                   l(s.max_overshoot, avoid::kD3ilMaxOvershoot)});
}
void print(const char* what, const avoid::TrackingStats& s) {
  std::printf(
      "%-28s median %.4f m, p95 %.4f m, lag %.2f steps, overshoot max %.4f / median %.4f m (%d "
      "boundaries)\n",
      what, s.median_error, s.p95_error, s.lag_steps, s.max_overshoot, s.median_overshoot, s.steps);
}
}  // namespace

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : avoid::kDefaultEpisodes;
  const unsigned long long seed = argc > 2 ? std::strtoull(argv[2], nullptr, 10) : 0;
  const std::string variants = argc > 3 ? argv[3] : "m1";
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  std::vector<Demo> demos;
  for (const char* v : {"m1", "m2", "m3"}) {
    if (variants.find(v) == std::string::npos) continue;
    for (auto& d : avoid::make_demos(v, n, seed)) demos.push_back(std::move(d));
  }
  std::printf("%zu demonstrations (%s x %d, seed %llu)\n", demos.size(), variants.c_str(), n, seed);
  EnvOptions stiff;
  stiff.plant = "stiff";
  print("stiff plant:", avoid::tracking_stats(demos, stiff, {}));
  print("tracking plant (defaults):", avoid::tracking_stats(demos, {}, {}));
  avoid::TrackingParams best{};
  double best_loss = 1e30;
  for (int delay : {0, 10}) {
    for (double omega = 8; omega <= 16.01; omega += 0.5) {
      for (double zeta = 0.06; zeta <= 0.2001; zeta += 0.01) {
        const avoid::TrackingParams p{omega, zeta, 0.0, delay};
        const double l = loss(avoid::tracking_stats(demos, {}, p));
        if (l < best_loss) {
          best_loss = l;
          best = p;
        }
      }
    }
  }
  std::printf("best: omega %.1f, zeta %.2f, v_max %.2f, delay %d substeps (loss %.4f)\n",
              best.omega, best.zeta, best.v_max, best.delay_substeps, best_loss);
  print("tracking plant (best):", avoid::tracking_stats(demos, {}, best));
  return 0;
}
