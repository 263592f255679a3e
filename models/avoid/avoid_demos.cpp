#include "models/avoid/avoid_demos.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "models/avoid/avoid_env.h"
#include "models/env.h"
#include "models/rng.h"

namespace dia::models::avoid {

Variant variant_by_name(const std::string& name) {
  if (name == "m1") return {"m1", {{5, 6}}};
  if (name == "m2") return {"m2", {{5, 7}}};
  if (name == "m3") return {"m3", {{5, 8}}};
  throw std::invalid_argument("unknown Avoid variant '" + name + "' (m1, m2 or m3)");
}

namespace {

struct P2 {
  double x, y;
};

// Where the rod's centre may cross each row in a mode: the gap between obstacles minus
// rod radius and a clearance a human would keep (1.2 cm from the obstacle's surface).
struct Range {
  double lo, hi;
};
Range pass_range(int mode) {
  switch (mode) {
    case 1: return {0.555, 0.62};
    case 2: return {0.30, 0.375};
    case 5: return {0.245, 0.30};
    case 6: return {0.398, 0.452};
    case 7: return {0.548, 0.602};
    case 8: return {0.698, 0.755};
    default: throw std::invalid_argument("avoid demonstrator: unsupported mode");
  }
}

// The desired path as x over y: the humans never move backwards in y (TASKS.md), so the
// path is a function of y, a cubic Hermite spline through the waypoints with finite-
// difference tangents (Catmull-Rom on non-uniform knots).
class PathXofY {
 public:
  explicit PathXofY(std::vector<P2> pts) : p_(std::move(pts)) {
    const std::size_t n = p_.size();
    m_.assign(n, 0.0);
    for (std::size_t i = 1; i + 1 < n; ++i) m_[i] = (p_[i + 1].x - p_[i - 1].x) / (p_[i + 1].y - p_[i - 1].y);
    m_[0] = (p_[1].x - p_[0].x) / (p_[1].y - p_[0].y);
    m_[n - 1] = (p_[n - 1].x - p_[n - 2].x) / (p_[n - 1].y - p_[n - 2].y);
  }
  double y_begin() const { return p_.front().y; }
  double y_end() const { return p_.back().y; }
  double x_at(double y) const {
    if (y <= p_.front().y) return p_.front().x;
    if (y >= p_.back().y) return p_.back().x;
    std::size_t i = 1;
    while (p_[i].y < y) ++i;
    const P2 a = p_[i - 1], b = p_[i];
    const double h = b.y - a.y, t = (y - a.y) / h, t2 = t * t, t3 = t2 * t;
    return (2 * t3 - 3 * t2 + 1) * a.x + (t3 - 2 * t2 + t) * h * m_[i - 1] + (-2 * t3 + 3 * t2) * b.x +
           (t3 - t2) * h * m_[i];
  }
  // Smallest gap between the rod's surface and any obstacle's along the path.
  double clearance() const {
    double c = 1e9;
    for (double y = y_begin(); y <= y_end(); y += 0.001) {
      const double x = x_at(y);
      for (const auto& o : kObstacles) c = std::min(c, std::hypot(x - o.x, y - o.y) - o.r - kRodRadius);
    }
    return c;
  }
  bool within_x(double lo, double hi) const {
    for (double y = y_begin(); y <= y_end(); y += 0.001) {
      const double x = x_at(y);
      if (x < lo || x > hi) return false;
    }
    return true;
  }

 private:
  std::vector<P2> p_;
  std::vector<double> m_;
};

// One sampled "human": waypoints through the chosen gaps (strictly increasing y) with
// random lateral offsets, crossing skews and detours between rows.
std::vector<P2> sample_waypoints(int final_mode, Rng& rng) {
  const int modes[3] = {1, 2, final_mode};
  double px[3];
  for (int r = 0; r < 3; ++r) {
    const Range g = pass_range(modes[r]);
    px[r] = rng.uniform(g.lo, g.hi);
  }
  std::vector<P2> w;
  w.push_back({kStartX, kStartY});
  // Some people set off straight ahead before turning towards the first gap.
  if (rng.chance(0.5)) w.push_back({kStartX + rng.uniform(-0.01, 0.02), kStartY + rng.uniform(0.05, 0.09)});
  for (int r = 0; r < 3; ++r) {
    const double ry = kRowY[static_cast<std::size_t>(r)];
    double dy_out = 0;
    if (rng.chance(0.5)) {
      // A diagonal crossing through one point in the gap.
      w.push_back({px[r], ry});
    } else {
      // A straighter crossing between an entry and an exit point, slightly skewed.
      const double dy_in = rng.uniform(0.02, 0.04);
      dy_out = rng.uniform(0.02, 0.04);
      const double skew = rng.uniform(-0.008, 0.008);
      w.push_back({px[r] - skew, ry - dy_in});
      w.push_back({px[r] + skew, ry + dy_out});
    }
    if (r < 2 && rng.chance(0.3)) {
      // A detour point between this row and the next: curvature varies person to person.
      const double ny = kRowY[static_cast<std::size_t>(r + 1)];
      const double my = 0.5 * (ry + dy_out + ny - 0.06);
      w.push_back({0.5 * (px[r] + px[r + 1]) + rng.uniform(-0.025, 0.025), my});
    }
  }
  const double end_x = std::clamp(px[2] + rng.uniform(-0.04, 0.04), 0.24, 0.76);
  w.push_back({end_x, kGoalY + rng.uniform(0.02, 0.05)});
  return w;
}

}  // namespace

Demo make_demo(int final_mode, uint64_t seed, int max_attempts, const EnvOptions& env_options) {
  Rng rng(seed);
  const Range check = pass_range(final_mode);  // throws for an unsupported mode
  (void)check;
  EnvOptions opt = env_options;
  opt.max_episode_steps = kDemoMaxSteps;
  AvoidEnv env(opt);
  for (int attempt = 1; attempt <= max_attempts; ++attempt) {
    const PathXofY path(sample_waypoints(final_mode, rng));
    // Geometric pre-check of the desired path: 6 mm from every obstacle, inside the arena.
    if (path.clearance() < 0.006 || !path.within_x(kXMin + 0.03, kXMax - 0.03)) continue;

    // Pace in y: a per-person fraction of the speed cap with a slow wander, so that y runs
    // at the cap on part of the steps (about half for the humans); a short ramp-up.
    const double pace = rng.uniform(0.9, 1.3);
    const double amp = rng.uniform(0.3, 0.7), period = rng.uniform(15.0, 40.0);
    const double phase = rng.uniform(0.0, 6.283185307179586);
    const double ramp = rng.uniform(2.0, 6.0);
    const double noise = rng.uniform(0.0, 0.0004);  // hand jitter in x
    const int hold = rng.integer(1, 3);             // steps the desired point rests at the end

    Demo d;
    d.obs_dim = kObsDim;
    d.action_dim = kActionDim;
    d.seed = seed;
    d.attempts = attempt;
    env.reset(seed);
    StepResult r;
    bool ok = true;
    int held = 0;
    for (int t = 0; t < kDemoMaxSteps && held < hold; ++t) {
      double dy = 0, dx = 0;
      if (env.desired_y() < path.y_end() - 1e-9) {
        const double f = std::min(1.0, (t + 1) / ramp) *
                         pace * (1.0 + amp * std::sin(6.283185307179586 * t / period + phase));
        dy = std::clamp(f, 0.15, 1.0) * kDemoSpeedCap;
        dy = std::min(dy, path.y_end() - env.desired_y());
        // Slow down in y where the path turns so steeply that x would exceed the cap.
        for (int k = 0; k < 20 && std::fabs(path.x_at(env.desired_y() + dy) - env.desired_x()) > kDemoSpeedCap; ++k) {
          dy *= 0.8;
        }
        dx = path.x_at(env.desired_y() + dy) - env.desired_x() + rng.normal(0.0, noise);
      } else {
        ++held;
      }
      // The humans' limits, on the float actions the env receives.
      const float a[2] = {std::clamp(static_cast<float>(dx), -kDemoSpeedCapF, kDemoSpeedCapF),
                          std::clamp(static_cast<float>(dy), 0.0f, kDemoSpeedCapF)};
      // The state the action is chosen from (D3IL's recording: des_c_pos[t], c_pos[t]).
      const float o[4] = {static_cast<float>(env.desired_x()), static_cast<float>(env.desired_y()),
                          static_cast<float>(env.actual_x()), static_cast<float>(env.actual_y())};
      r = d.step_and_record(env, o, a);
      if (r.info.collided) {
        ok = false;
        break;
      }
    }
    if (!ok || env.actual_y() <= kGoalY) continue;
    if (d.num_steps < kDemoMinLength || d.num_steps > kDemoMaxLength) continue;
    const auto& m = r.info.modes;
    if (m[0] != 1 || m[1] != 2 || m[2] != final_mode) continue;
    d.modes = m;
    d.success = true;  // reached y > 0.4 without collision through the intended modes
    d.label = "1-2-" + std::to_string(final_mode);
    return d;
  }
  throw std::runtime_error("avoid demonstrator: no valid path for mode " +
                           std::to_string(final_mode) + " in " + std::to_string(max_attempts) +
                           " attempts");
}

std::vector<Demo> make_demos(const std::string& variant, int episodes, uint64_t seed,
                             const EnvOptions& env_options) {
  const Variant v = variant_by_name(variant);
  if (episodes < 1) throw std::invalid_argument("avoid demos: episodes must be >= 1");
  std::vector<Demo> out;
  out.reserve(static_cast<std::size_t>(episodes));
  for (int i = 0; i < episodes; ++i) {
    out.push_back(make_demo(v.final_modes[static_cast<std::size_t>(i % 2)],
                            derive_seed(seed, static_cast<uint64_t>(i), 0), 500, env_options));
  }
  return out;
}

}  // namespace dia::models::avoid
