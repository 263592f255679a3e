// A scripted Avoid controller that moves the desired position as fast as a per-axis action
// bound allows, along a chosen collision-free route through mode 5 (row 3, x < 0.35) and
// over y = 0.4: the return ceiling of the task for policies whose actions live in that
// bound (models/README.md "Avoid: the return ceiling").
#pragma once

#include <array>
#include <string>
#include <vector>

#include "models/env.h"

namespace dia::bench {

// Per-axis limits of one action (a desired-position delta per env step), in metres. A
// DPPO-style policy's limits are its dataset's action min/max (the denoised action is
// clipped to [-1, 1] before unnormalisation).
struct ActionBounds {
  double x_lo = -0.0125, x_hi = 0.0125, y_lo = -0.0125, y_hi = 0.0125;
  static ActionBounds symmetric(double b) { return {-b, b, -b, b}; }
};

// Which gap of each obstacle row the route takes: row 1 left (mode 0) or right (1), row 2
// left (2), middle (3) or right (4); row 3 is always mode 5 (left of x 0.35).
// While the desired y is within `window` of a row's obstacles (their radius + the rod's +
// window_margin), the desired x stays inside the gap (shrunk by gap_margin on each side).
// Elsewhere x heads at the bound for x_final, clamped into the next row's gap, and y
// advances at the bound unless x could not reach the next gap in time, in which case y
// slows so that both arrive together (a turn at the corner of the action box). Full
// speed in y is otherwise always best: the plant's step response is never negative, so no
// pause brings the rod to a given y earlier.
struct Route {
  int row1_mode = 0;  // 0 or 1
  int row2_mode = 2;  // 2, 3 or 4
  double x_final = 0.26;
  double gap_margin = 0.01;
  double window_margin = 0.01;  // < 0 cuts the corners of the round obstacles
  double y_stop = 0.5;          // the desired y rests here (well past the goal line)
  std::string label() const;
};

struct RouteResult {
  Route route;
  double ret = 0;          // sum of the 100 step rewards
  int first_success = -1;  // env steps until the first step with reward >= 2 (as dia eval)
  bool success = false;    // DPPO's criterion: best chunk (4 steps) reward / 4 >= 2
  bool collided = false;
  std::array<int, 3> modes{{-1, -1, -1}};
  double min_clearance = 0;  // rod surface to the nearest obstacle surface, at step ends
  // Env steps taken with the desired y (before the step) in each band until it first
  // passes the goal line: start..row 1, row 1..row 2, row 2..row 3, row 3..0.4.
  std::array<int, 4> band_steps{{0, 0, 0, 0}};
};

// The band of a desired y for RouteResult::band_steps (-1: past the goal line).
int y_band(double y);

// One episode of AvoidEnv(options) driven along `route` within `bounds`. Throws
// std::invalid_argument for bounds that do not allow moving left, right and up.
RouteResult run_route(const Route& route, const ActionBounds& bounds,
                      const models::EnvOptions& options = {});

// The search: every row-1 side, the left and middle gaps of row 2, x_final 0.24 / 0.27,
// gap margins 0.005..0.03 and window margins -0.035..0.01. Returns every route's result, best
// first: routes without a collision, by return, then earliest first success, then clearance.
std::vector<RouteResult> search_routes(const ActionBounds& bounds,
                                       const models::EnvOptions& options = {});

}  // namespace dia::bench
