// How closely the Avoid rod follows its desired position, measured the way the D3IL human
// demonstrations were (TASKS.md "Avoid"; models/README.md "The tracking plant"): the
// statistics the tracking plant is fitted to and tested against.
#pragma once

#include <vector>

#include "models/avoid/avoid_env.h"
#include "models/demos.h"

namespace dia::models::avoid {

struct TrackingStats {
  // |actual - desired| at every step boundary of every demonstration (both sampled at the
  // same instant, as D3IL records des_c_pos and c_pos), in metres.
  double median_error = 0, p95_error = 0;
  // The shift (env steps, resolution 0.05) of the desired path that best explains the
  // actual one: argmin_k mean_t |actual(t) - desired(t - k)|, desired linear in between.
  double lag_steps = 0;
  // After the desired point stops (the demonstration's final rest, extended by
  // kSettleSteps steps at rest): how far the rod passes it along the last direction of
  // motion, max (and median) over demonstrations, in metres.
  double max_overshoot = 0, median_overshoot = 0;
  int steps = 0;  // boundaries measured
};

// D3IL's figures (TASKS.md, the 96 human demonstrations).
constexpr double kD3ilMedianError = 0.016, kD3ilP95Error = 0.05, kD3ilLagSteps = 1.0,
                 kD3ilMaxOvershoot = 0.06;
constexpr int kSettleSteps = 20;

// Replays each demonstration's actions open loop in AvoidEnv(options, params) and
// measures. Throws std::invalid_argument for an empty list or a demonstration whose
// desired point never stops.
TrackingStats tracking_stats(const std::vector<Demo>& demos, const EnvOptions& options,
                             const TrackingParams& params);

}  // namespace dia::models::avoid
