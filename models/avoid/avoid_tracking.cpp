#include "models/avoid/avoid_tracking.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace dia::models::avoid {

namespace {
using P = std::array<double, 2>;

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double w = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - w) + v[i + 1] * w : v[i];
}

struct Trace {
  std::vector<P> des, act;  // at boundaries 0..T+settle
  int stop = 0;             // first boundary at which the desired point is at its final rest
};
}  // namespace

TrackingStats tracking_stats(const std::vector<Demo>& demos, const EnvOptions& options,
                             const TrackingParams& params) {
  if (demos.empty()) throw std::invalid_argument("tracking_stats: no demonstrations");
  EnvOptions opt = options;
  opt.max_episode_steps = 0;
  std::vector<Trace> traces;
  for (const Demo& d : demos) {
    opt.max_episode_steps = d.num_steps + kSettleSteps;
    AvoidEnv env(opt, params);
    env.reset(d.seed);
    Trace tr;
    tr.des.push_back({env.desired_x(), env.desired_y()});
    tr.act.push_back({env.actual_x(), env.actual_y()});
    int last_move = -1;
    for (int t = 0; t < d.num_steps + kSettleSteps; ++t) {
      const float zero[2] = {0.f, 0.f};
      const float* a = t < d.num_steps ? d.actions.data() + 2 * t : zero;
      if (a[0] != 0.f || a[1] != 0.f) last_move = t;
      env.step(a, 2);
      tr.des.push_back({env.desired_x(), env.desired_y()});
      tr.act.push_back({env.actual_x(), env.actual_y()});
    }
    if (last_move < 2) throw std::invalid_argument("tracking_stats: a demonstration never moves");
    tr.stop = last_move + 1;
    traces.push_back(std::move(tr));
  }
  TrackingStats s;
  std::vector<double> err, over;
  for (const Trace& tr : traces) {
    // The error over the demonstration itself (its rest included), not the added settle.
    const int T = static_cast<int>(tr.des.size()) - 1 - kSettleSteps;
    for (int t = 0; t <= T; ++t) {
      err.push_back(std::hypot(tr.act[t][0] - tr.des[t][0], tr.act[t][1] - tr.des[t][1]));
    }
    const P end = tr.des[static_cast<std::size_t>(tr.stop)];
    const P from = tr.des[static_cast<std::size_t>(std::max(0, tr.stop - 3))];
    const double n = std::hypot(end[0] - from[0], end[1] - from[1]);
    const P u = {(end[0] - from[0]) / n, (end[1] - from[1]) / n};
    double o = 0;
    for (std::size_t t = static_cast<std::size_t>(tr.stop); t < tr.act.size(); ++t) {
      o = std::max(o, (tr.act[t][0] - end[0]) * u[0] + (tr.act[t][1] - end[1]) * u[1]);
    }
    over.push_back(o);
  }
  s.steps = static_cast<int>(err.size());
  s.median_error = quantile(err, 0.5);
  s.p95_error = quantile(err, 0.95);
  s.max_overshoot = *std::max_element(over.begin(), over.end());
  s.median_overshoot = quantile(over, 0.5);
  double best = std::numeric_limits<double>::infinity();
  for (int k20 = 0; k20 <= 100; ++k20) {
    const double k = 0.05 * k20;
    double sum = 0;
    long n = 0;
    for (const Trace& tr : traces) {
      for (int t = static_cast<int>(std::ceil(k)); t <= tr.stop; ++t) {
        const double tk = t - k;
        const int i = static_cast<int>(std::floor(tk));
        const double w = tk - i;
        const P& a = tr.des[static_cast<std::size_t>(i)];
        const P& b = tr.des[static_cast<std::size_t>(std::min(i + 1, t))];
        const double dx = tr.act[t][0] - (a[0] * (1 - w) + b[0] * w);
        const double dy = tr.act[t][1] - (a[1] * (1 - w) + b[1] * w);
        sum += std::hypot(dx, dy);
        ++n;
      }
    }
    if (sum / n < best) {
      best = sum / n;
      s.lag_steps = k;
    }
  }
  return s;
}

}  // namespace dia::models::avoid
