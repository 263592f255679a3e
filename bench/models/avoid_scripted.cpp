#include "bench/models/avoid_scripted.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "models/avoid/avoid_env.h"

namespace dia::bench {

namespace av = models::avoid;

std::string Route::label() const {
  char buf[96];
  std::snprintf(buf, sizeof buf, "modes %d-%d-5 x_final %.2f margins %.3f/%.3f", row1_mode,
                row2_mode, x_final, gap_margin, window_margin);
  return buf;
}

namespace {

double clearance(double x, double y) {
  double c = std::numeric_limits<double>::infinity();
  for (const auto& o : av::kObstacles)
    c = std::min(c, std::hypot(x - o.x, y - o.y) - o.r - av::kRodRadius);
  return c;
}

struct Gap {
  double lo, hi;   // allowed desired x while passing the row
  double y, half;  // the row's y and the window half-height
};

// The rod's centre must stay an obstacle radius + the rod's radius from each obstacle
// centre; the gaps below are that, shrunk by the margin.
std::array<Gap, 3> gaps(const Route& r) {
  const auto& o = av::kObstacles;
  const double rr = av::kRodRadius, m = r.gap_margin, lo = av::kXMin + 0.005,
               hi = av::kXMax - 0.005;
  const double e1 = o[0].r + rr, e2 = o[1].r + rr, e3 = o[3].r + rr;
  Gap g1{lo, hi, o[0].y, e1 + r.window_margin};
  if (r.row1_mode == 0)
    g1.hi = o[0].x - e1 - m;
  else
    g1.lo = o[0].x + e1 + m;
  Gap g2{lo, hi, o[1].y, e2 + r.window_margin};
  if (r.row2_mode == 2)
    g2.hi = o[1].x - e2 - m;
  else if (r.row2_mode == 3)
    g2 = {o[1].x + e2 + m, o[2].x - e2 - m, o[1].y, g2.half};
  else
    g2.lo = o[2].x + e2 + m;
  const Gap g3{lo, o[3].x - e3 - m, o[3].y, e3 + r.window_margin};
  return {{g1, g2, g3}};
}

}  // namespace

int y_band(double y) {
  if (y > av::kGoalY) return -1;
  int b = 0;
  while (b < 3 && y > av::kRowY[static_cast<std::size_t>(b)]) ++b;
  return b;
}

RouteResult run_route(const Route& route, const ActionBounds& b,
                      const models::EnvOptions& options) {
  if (!(b.x_lo < 0 && b.x_hi > 0 && b.y_hi > 0) || !std::isfinite(b.x_lo) ||
      !std::isfinite(b.x_hi) || !std::isfinite(b.y_hi)) {
    throw std::invalid_argument(
        "avoid_scripted: the bounds must allow moving left, right and up (x_lo < 0 < x_hi, y_hi > "
        "0)");
  }
  if ((route.row1_mode != 0 && route.row1_mode != 1) || route.row2_mode < 2 ||
      route.row2_mode > 4) {
    throw std::invalid_argument("avoid_scripted: row 1 mode must be 0 or 1, row 2 mode 2..4");
  }
  const std::array<Gap, 3> g = gaps(route);
  models::AvoidEnv env(options);
  env.reset(0);
  RouteResult r;
  r.route = route;
  r.min_clearance = clearance(env.actual_x(), env.actual_y());
  double chunk = 0, best_chunk = -std::numeric_limits<double>::infinity();
  int in_chunk = 0;
  while (!env.done()) {
    const double yd = env.desired_y(), xd = env.desired_x();
    // The next row whose window is not yet behind the desired point.
    int k = 0;
    while (k < 3 && yd > g[k].y + g[k].half) ++k;
    double aim = route.x_final, dy = std::clamp(route.y_stop - yd, 0.0, b.y_hi);
    if (k < 3) {
      aim = std::clamp(route.x_final, g[k].lo, g[k].hi);
      // Outside the gap: y may only advance as fast as x can close the distance to it
      // before the window starts (inside the window: not at all).
      const double dist = xd < g[k].lo ? g[k].lo - xd : (xd > g[k].hi ? xd - g[k].hi : 0.0);
      if (dist > 0) {
        const double steps = dist / (xd < g[k].lo ? b.x_hi : -b.x_lo);
        const double room = g[k].y - g[k].half - yd;
        dy = std::clamp(room / steps, 0.0, dy);
      }
    }
    const double dx = std::clamp(aim - xd, b.x_lo, b.x_hi);
    // The env takes float actions, as from a policy; clamped in float so that rounding
    // never steps outside the bound.
    const float a[2] = {
        std::clamp(static_cast<float>(dx), static_cast<float>(b.x_lo), static_cast<float>(b.x_hi)),
        std::clamp(static_cast<float>(dy), 0.0f, static_cast<float>(b.y_hi))};
    if (y_band(yd) >= 0) ++r.band_steps[static_cast<std::size_t>(y_band(yd))];
    const models::StepResult s = env.step(a, 2);
    r.ret += s.reward;
    if (s.info.success && r.first_success < 0) r.first_success = s.info.elapsed_steps;
    chunk += s.reward;
    if (++in_chunk == 4 || env.done()) {
      best_chunk = std::max(best_chunk, chunk / 4);
      chunk = 0;
      in_chunk = 0;
    }
    r.collided = r.collided || s.info.collided;
    r.min_clearance = std::min(r.min_clearance, clearance(env.actual_x(), env.actual_y()));
    for (int m = 0; m < 3; ++m)
      r.modes[static_cast<std::size_t>(m)] = s.info.modes[static_cast<std::size_t>(m)];
  }
  r.success = best_chunk >= av::kSuccessThreshold;
  return r;
}

std::vector<RouteResult> search_routes(const ActionBounds& bounds,
                                       const models::EnvOptions& options) {
  std::vector<RouteResult> out;
  for (int m1 : {0, 1}) {
    for (int m2 : {2, 3}) {
      for (double xf : {0.24, 0.27}) {
        for (double gm : {0.005, 0.01, 0.02, 0.03}) {
          // Negative window margins cut the corners of the round obstacles.
          for (double wm : {-0.035, -0.03, -0.02, -0.01, 0.0, 0.01}) {
            Route rt;
            rt.row1_mode = m1;
            rt.row2_mode = m2;
            rt.x_final = xf;
            rt.gap_margin = gm;
            rt.window_margin = wm;
            out.push_back(run_route(rt, bounds, options));
          }
        }
      }
    }
  }
  std::stable_sort(out.begin(), out.end(), [](const RouteResult& a, const RouteResult& b) {
    if (a.collided != b.collided) return !a.collided;
    if (a.ret != b.ret) return a.ret > b.ret;
    const int fa = a.first_success < 0 ? 1 << 20 : a.first_success;
    const int fb = b.first_success < 0 ? 1 << 20 : b.first_success;
    if (fa != fb) return fa < fb;
    return a.min_clearance > b.min_clearance;
  });
  return out;
}

}  // namespace dia::bench
