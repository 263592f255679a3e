#include "models/avoid/avoid_demos.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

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

// Centripetal Catmull-Rom through the points, sampled densely and re-parameterised by arc
// length: a smooth curve with no overshoot loops, whatever the waypoint spacing.
class Path {
 public:
  explicit Path(const std::vector<P2>& pts) {
    const std::size_t n = pts.size();
    std::vector<P2> q;
    q.reserve(n + 2);
    q.push_back({2 * pts[0].x - pts[1].x, 2 * pts[0].y - pts[1].y});
    q.insert(q.end(), pts.begin(), pts.end());
    q.push_back({2 * pts[n - 1].x - pts[n - 2].x, 2 * pts[n - 1].y - pts[n - 2].y});
    auto tj = [](double t, P2 a, P2 b) {
      return t + std::pow(std::hypot(b.x - a.x, b.y - a.y), 0.5) + 1e-9;
    };
    samples_.push_back(pts[0]);
    for (std::size_t i = 1; i + 2 < q.size(); ++i) {
      const P2 p0 = q[i - 1], p1 = q[i], p2 = q[i + 1], p3 = q[i + 2];
      const double t0 = 0, t1 = tj(t0, p0, p1), t2 = tj(t1, p1, p2), t3 = tj(t2, p2, p3);
      constexpr int kPerSegment = 200;
      for (int k = 1; k <= kPerSegment; ++k) {
        const double t = t1 + (t2 - t1) * k / kPerSegment;
        auto lerp = [](P2 a, P2 b, double ta, double tb, double tt) {
          const double w = (tt - ta) / (tb - ta);
          return P2{a.x + (b.x - a.x) * w, a.y + (b.y - a.y) * w};
        };
        const P2 a1 = lerp(p0, p1, t0, t1, t), a2 = lerp(p1, p2, t1, t2, t), a3 = lerp(p2, p3, t2, t3, t);
        const P2 b1 = lerp(a1, a2, t0, t2, t), b2 = lerp(a2, a3, t1, t3, t);
        samples_.push_back(lerp(b1, b2, t1, t2, t));
      }
    }
    arc_.assign(samples_.size(), 0.0);
    for (std::size_t i = 1; i < samples_.size(); ++i) {
      arc_[i] = arc_[i - 1] + std::hypot(samples_[i].x - samples_[i - 1].x,
                                         samples_[i].y - samples_[i - 1].y);
    }
  }
  double length() const { return arc_.back(); }
  P2 at(double s) const {  // point at arc length s (clamped to the ends)
    if (s <= 0) return samples_.front();
    if (s >= length()) return samples_.back();
    const auto it = std::upper_bound(arc_.begin(), arc_.end(), s);
    const std::size_t i = static_cast<std::size_t>(it - arc_.begin());
    const double w = (s - arc_[i - 1]) / std::max(arc_[i] - arc_[i - 1], 1e-12);
    return {samples_[i - 1].x + (samples_[i].x - samples_[i - 1].x) * w,
            samples_[i - 1].y + (samples_[i].y - samples_[i - 1].y) * w};
  }
  // Smallest gap between the rod's surface and any obstacle's along the path.
  double clearance() const {
    double c = 1e9;
    for (const P2& p : samples_) {
      for (const auto& o : kObstacles) c = std::min(c, std::hypot(p.x - o.x, p.y - o.y) - o.r - kRodRadius);
    }
    return c;
  }
  // Arc length at which the path first reaches height y.
  double arc_at_y(double y) const {
    for (std::size_t i = 0; i < samples_.size(); ++i) {
      if (samples_[i].y >= y) return arc_[i];
    }
    return length();
  }
  bool within_x(double lo, double hi) const {
    for (const P2& p : samples_) {
      if (p.x < lo || p.x > hi) return false;
    }
    return true;
  }

 private:
  std::vector<P2> samples_;
  std::vector<double> arc_;
};

// One sampled "human": waypoints through the chosen gaps with random lateral offsets,
// row crossing angles and detours between rows.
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
  if (rng.chance(0.5)) w.push_back({kStartX + rng.uniform(-0.01, 0.03), kStartY + rng.uniform(0.05, 0.09)});
  for (int r = 0; r < 3; ++r) {
    const double ry = kRowY[static_cast<std::size_t>(r)];
    const double dy_in = rng.uniform(0.035, 0.06), dy_out = rng.uniform(0.035, 0.06);
    const double skew = rng.uniform(-0.012, 0.012);  // crossing not quite straight
    w.push_back({px[r] - skew, ry - dy_in});
    w.push_back({px[r] + skew, ry + dy_out});
    if (r < 2) {
      // A detour point between this row and the next: curvature varies person to person.
      const double ny = kRowY[static_cast<std::size_t>(r + 1)];
      const double my = 0.5 * (ry + dy_out + ny - 0.045);
      const double mx = 0.5 * (px[r] + px[r + 1]) + rng.uniform(-0.03, 0.03);
      if (rng.chance(0.7)) w.push_back({mx, my});
    }
  }
  const double end_x = std::clamp(px[2] + rng.uniform(-0.06, 0.06), 0.24, 0.76);
  w.push_back({end_x, kGoalY + rng.uniform(0.03, 0.06)});
  w.push_back({end_x + rng.uniform(-0.02, 0.02), kGoalY + 0.15});  // run-out beyond the goal
  return w;
}

}  // namespace

Demo make_demo(int final_mode, uint64_t seed, int max_attempts) {
  Rng rng(seed);
  const Range check = pass_range(final_mode);  // throws for an unsupported mode
  (void)check;
  EnvOptions opt;
  opt.max_episode_steps = kDemoMaxSteps;
  AvoidEnv env(opt);
  for (int attempt = 1; attempt <= max_attempts; ++attempt) {
    const Path path(sample_waypoints(final_mode, rng));
    // Geometric pre-check: keep 8 mm from every obstacle and inside the arena.
    if (path.clearance() < 0.008 || !path.within_x(kXMin + 0.03, kXMax - 0.03)) continue;

    // Speed profile: a ramp-up, then a wandering speed around a per-person pace.
    const double goal_arc = path.arc_at_y(kGoalY);
    // Steps to reach the goal line: every demonstration must finish well inside the
    // 100-step episode that BC policies and fine-tuning are evaluated on (TASKS.md), or
    // the cloned policy learns a pace that never reaches y > 0.4 in time.
    const double goal_steps = rng.uniform(40.0, 80.0);
    const double base = goal_arc / goal_steps;
    const double ramp = rng.uniform(3.0, 10.0);
    const double amp = rng.uniform(0.0, 0.35), period = rng.uniform(25.0, 80.0);
    const double phase = rng.uniform(0.0, 6.283185307179586);
    const double noise = rng.uniform(0.0, 0.0006);
    const int extra = rng.integer(3, 8);  // steps kept after crossing y = 0.4

    Demo d;
    d.obs_dim = kObsDim;
    d.action_dim = kActionDim;
    d.seed = seed;
    d.attempts = attempt;
    std::vector<float> obs = env.reset(seed);
    double s = 0.0;
    int after_goal = -1;
    bool ok = true;
    StepResult r;
    for (int t = 0; t < kDemoMaxSteps; ++t) {
      const double v = base * std::min(1.0, (t + 1) / ramp) *
                       (1.0 + amp * std::sin(6.283185307179586 * t / period + phase));
      s += std::max(v, 0.2 * base);
      const P2 target = path.at(s);
      // Feedback on the desired position: noise perturbs single actions but never
      // accumulates into a drift of the path.
      const float a[2] = {static_cast<float>(target.x - env.desired_x() + rng.normal(0.0, noise)),
                          static_cast<float>(target.y - env.desired_y() + rng.normal(0.0, noise))};
      d.obs.insert(d.obs.end(), obs.begin(), obs.end());
      d.actions.insert(d.actions.end(), a, a + 2);
      r = env.step(a, 2);
      d.rewards.push_back(static_cast<float>(r.reward));
      obs = r.obs;
      ++d.num_steps;
      if (r.info.collided) {
        ok = false;
        break;
      }
      if (after_goal < 0 && env.actual_y() > kGoalY) after_goal = 0;
      if (after_goal >= 0 && ++after_goal > extra) break;
    }
    if (!ok || after_goal < 0) continue;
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

std::vector<Demo> make_demos(const std::string& variant, int episodes, uint64_t seed) {
  const Variant v = variant_by_name(variant);
  if (episodes < 1) throw std::invalid_argument("avoid demos: episodes must be >= 1");
  std::vector<Demo> out;
  out.reserve(static_cast<std::size_t>(episodes));
  for (int i = 0; i < episodes; ++i) {
    out.push_back(make_demo(v.final_modes[static_cast<std::size_t>(i % 2)],
                            derive_seed(seed, static_cast<uint64_t>(i), 0)));
  }
  return out;
}

}  // namespace dia::models::avoid
