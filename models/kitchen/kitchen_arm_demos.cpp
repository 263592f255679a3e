#include "models/kitchen/kitchen_arm_demos.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "models/arms/dls_ik.h"

namespace dia::models::kitchen_arm {

namespace {

// The hand pointing down, its x axis along world x (the fingers close along world y).
constexpr double kDown[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1};
// Down and turned 90 degrees about z: the hand's long side along world x, its 5 cm side facing
// a cabinet door.
constexpr double kDownTurned[9] = {0, 1, 0, 1, 0, 0, 0, 0, -1};
constexpr double kStepTime = kSubsteps * 0.002;  // s per env step

std::array<double, 3> body_pos(const KitchenArmEnv& env, const char* body) {
  const int b = require_id(env.model(), mjOBJ_BODY, body);
  const mjtNum* p = env.data()->xpos + 3 * b;
  return {p[0], p[1], p[2]};
}

// A lever pushed in -x: above its +x side, down to 4.5 cm above the pivot, through to 7 cm
// past the pivot (the lever then lies near its range's end), back up.
std::vector<Waypoint> lever(const std::array<double, 3>& pivot, double past) {
  const double x = pivot[0], y = pivot[1], z = pivot[2];
  return {{{x + 0.035, y, z + 0.18}, 0},
          {{x + 0.035, y, z + 0.045}, 1},
          {{x - past, y, z + 0.045}, 2},
          {{x - past, y, z + 0.18}, 0}};
}

}  // namespace

std::vector<Waypoint> subtask_waypoints(const KitchenArmEnv& env, int e) {
  switch (e) {
    case kBottomBurner: return lever(body_pos(env, "knob_bl"), 0.07);
    case kTopBurner: return lever(body_pos(env, "knob_tl"), 0.07);
    case kLightSwitch: return lever(body_pos(env, "light_switch"), 0.06);
    case kSlideCabinet: {
      // The hand turned (its 5 cm side towards the door), the closed fingers' tips level with
      // the handle's top 5 cm: in front of the handle's left face, in, pushed 0.40 m in +x, out.
      const auto door = body_pos(env, "slide_cabinet");
      const double x = door[0] - 0.13 - 0.023, y = door[1] - 0.04, z = door[2] - 0.05 + 0.07 - 0.045;
      return {{{x, y - 0.15, z}, 0, false, true}, {{x, y, z}, 1, false, true},
              {{x + 0.40, y, z}, 2, false, true}, {{x + 0.40, y - 0.15, z}, 0, false, true}};
    }
    case kKettle: {
      // Open above the handle bar, down around it, close, lift 8 cm, carry over the goal
      // (D4RL's top left burner), put it down, open, up.
      const auto k = body_pos(env, "kettle");
      const auto& g = goal_values();
      const double hx = k[0], hy = k[1], hz = k[2] + 0.098;
      const double gx = g[kSliceOffset[kKettle]], gy = g[kSliceOffset[kKettle] + 1];
      const double gz = g[kSliceOffset[kKettle] + 2] + 0.098 + 0.005;
      return {{{hx, hy, hz + 0.10}, 0, true},  {{hx, hy, hz}, 1, true},
              {{hx, hy, hz}, 6, false},        {{hx, hy, hz + 0.08}, 0, false},
              {{gx, gy, gz + 0.08}, 0, false}, {{gx, gy, gz}, 1, false},
              {{gx, gy, gz}, 5, true},         {{gx, gy, gz + 0.10}, 0, true}};
    }
    case kMicrowave: {
      // Closed fingers down into the gap between the door and the T handle's bar, above the
      // standoff (the hand's box clears the door's top); along the arc about the hinge in
      // steps of 0.1 rad to -0.9 rad (D4RL completes at -0.45; further is out of reach),
      // pulling the bar; up out of the gap.
      const auto h = body_pos(env, "microwave_door");
      const double r = std::hypot(0.27, 0.04), phi = std::atan2(-0.04, 0.27), z = h[2] + 0.06;
      auto at = [&](double theta, double dz) {
        return std::array<double, 3>{h[0] + r * std::cos(theta + phi), h[1] + r * std::sin(theta + phi), z + dz};
      };
      std::vector<Waypoint> w = {{at(0, 0.10), 0}, {at(0, 0), 1}};
      for (int k = 1; k <= 9; ++k) w.push_back({at(-0.1 * k, 0), 0});
      w.push_back({at(-0.9, 0.12), 0});
      return w;
    }
    default:
      throw std::invalid_argument("kitchen arm demos: no demonstrator for '" + element_names()[e] +
                                  "' yet (models/README.md \"Kitchen on the arm\")");
  }
}

ArmDriver::ArmDriver(const KitchenArmEnv& env) : arm_(env.model()), scratch_(make_data(env.model())) {}

double ArmDriver::distance(const KitchenArmEnv& env, const std::array<double, 3>& target) const {
  const auto tcp = arm_.tcp_pose(env.data());
  double s = 0;
  for (int k = 0; k < 3; ++k) s += (tcp.p[k] - target[k]) * (tcp.p[k] - target[k]);
  return std::sqrt(s);
}

std::vector<float> ArmDriver::action_towards(const KitchenArmEnv& env, const std::vector<float>& obs,
                                             const std::array<double, 3>& target, double max_step,
                                             bool open, bool turned) {
  const auto tcp = arm_.tcp_pose(env.data());
  std::array<double, 3> d{}, setpoint{};
  double n = 0;
  for (int k = 0; k < 3; ++k) {
    d[k] = target[k] - tcp.p[k];
    n += d[k] * d[k];
  }
  n = std::sqrt(n);
  const double f = n > max_step ? max_step / n : 1.0;
  for (int k = 0; k < 3; ++k) setpoint[k] = tcp.p[k] + f * d[k];
  panda::IkOptions o;
  o.iterations = 30;
  double err = 0;
  const auto q = panda::solve_ik(env.model(), scratch_.get(), arm_, env.robot(), setpoint, turned ? kDownTurned : kDown, &err, o);
  std::vector<float> a(kActionDim);
  for (int j = 0; j < panda::kArmJoints; ++j)
    a[j] = static_cast<float>(std::clamp((q[j] - obs[j]) / (kActionScale * kStepTime), -1.0, 1.0));
  a[7] = a[8] = open ? 1.f : -1.f;
  return a;
}

Demo make_arm_demo(const std::string& task, const std::vector<int>& plan, uint64_t seed,
                   double max_step, int max_steps) {
  EnvOptions opt;
  opt.max_episode_steps = max_steps;
  KitchenArmEnv env(task, opt);
  ArmDriver driver(env);
  Demo demo;
  demo.obs_dim = kObsDim;
  demo.action_dim = kActionDim;
  demo.seed = seed;
  auto obs = env.reset(seed);
  std::vector<Waypoint> wps;
  for (int e : plan) {
    const auto w = subtask_waypoints(env, e);
    wps.insert(wps.end(), w.begin(), w.end());
  }
  bool ended = false;
  auto step = [&](const Waypoint& target) {
    const auto a = driver.action_towards(env, obs, target.p, max_step, target.open, target.turned);
    const auto r = demo.step_and_record(env, obs.data(), a.data());
    obs = r.obs;
    demo.success = demo.success || r.info.success;
    ended = r.terminated || r.truncated;
  };
  for (const auto& w : wps) {
    // Reached within 1 cm; given up when the last 3 steps brought the TCP less than 3 mm
    // closer (blocked: a handle, a stop, the arm's reach) or after 40 steps.
    std::vector<double> dist = {driver.distance(env, w.p)};
    for (int t = 0; t < 40 && !ended && dist.back() > 0.01; ++t) {
      step(w);
      dist.push_back(driver.distance(env, w.p));
      if (dist.size() > 3 && dist[dist.size() - 4] - dist.back() < 0.003) break;
    }
    for (int t = 0; t < w.hold && !ended; ++t) step(w);
    if (ended) break;
  }
  const Waypoint rest = wps.empty() ? Waypoint{} : wps.back();
  for (int t = 0; t < 3 && !ended && !wps.empty(); ++t) step(rest);
  demo.subtasks = env.completion_order();
  demo.targets_completed = env.targets_completed();
  return demo;
}

}  // namespace dia::models::kitchen_arm
