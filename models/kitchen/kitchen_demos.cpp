#include "models/kitchen/kitchen_demos.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "models/env.h"
#include "models/kitchen/kitchen_env.h"
#include "models/rng.h"

namespace dia::models::kitchen {

namespace {

// Scene geometry the controllers aim at (scene.xml; eef = 1 cm above the fingertips).
constexpr double kSafeZ = 1.12;  // travel height: the fingertips clear the microwave top
constexpr double kHinge[2] = {-0.65, 0.355};  // microwave hinge (x, y)
constexpr double kHook[2] = {0.27, -0.04};    // the middle of the gap behind the handle, door frame
constexpr double kHookZ = 0.965;   // fingertips 2.4 cm above the standoff, palm above the door
constexpr double kLeverZ = 0.895;  // fingertips 3.5 cm above a lever's pivot
constexpr double kKnobX[2] = {-0.05, 0.05};  // bottom, top knob pivots (y 0.12)
constexpr double kKnobY = 0.12;
constexpr double kLightX = 0.25, kLightY = 0.5;
constexpr double kSlideHandleX = 0.41;  // the handle's left face at slide 0
constexpr double kSlideY = 0.515, kSlideZ = 0.87;
constexpr double kFingerHalfX = 0.012;
constexpr double kHandleAbove = 0.098;  // kettle handle bar above the kettle's centre

struct Waypoint {
  double p[3];
  double grip;           // -1 open, +1 closed
  double tol;            // reached when the eef is this close (m)
  int hold = 0;          // steps to stay once reached (closing or opening the fingers)
  int max_steps = 40;    // give up on it after this many steps (a blocked hand moves on)
  bool precise = false;  // a careful move next to a handle or lever: a quarter of the wobble
};

Waypoint wp(double x, double y, double z, double grip, double tol = 0.012, int hold = 0,
            bool precise = false) {
  Waypoint w;
  w.precise = precise;
  w.p[0] = x;
  w.p[1] = y;
  w.p[2] = z;
  w.grip = grip;
  w.tol = tol;
  w.hold = hold;
  return w;
}

std::array<double, 2> hook_point(double angle) {  // the hook point with the door at `angle`
  const double c = std::cos(angle), s = std::sin(angle);
  return {kHinge[0] + c * kHook[0] - s * kHook[1], kHinge[1] + s * kHook[0] + c * kHook[1]};
}

// The waypoints of one subtask from the current state; `j` jitters the contact points by a
// few millimetres per demonstration.
std::vector<Waypoint> plan_subtask(int e, const KitchenEnv& env, Rng& rng) {
  const auto obj = env.objects();
  const auto eef = env.eef();
  auto j = [&](double a) { return rng.uniform(-a, a); };
  std::vector<Waypoint> w;
  // Every subtask starts by going up to the travel height where the hand is.
  if (eef[2] < kSafeZ - 0.02) w.push_back(wp(eef[0], eef[1], kSafeZ, +1, 0.02));
  switch (e) {
    case kBottomBurner:
    case kTopBurner:
    case kLightSwitch: {
      // Push a lever over: come down right of it, push it in -x at 3.5 cm above the
      // pivot, back up. The light switch stops at its range, so it is pushed less far.
      const double px = e == kLightSwitch ? kLightX : kKnobX[e],
                   py = e == kLightSwitch ? kLightY : kKnobY;
      const double end = e == kLightSwitch ? px - 0.02 : px - 0.045;
      const double y = py + j(0.004), z = kLeverZ + j(0.004);
      w.push_back(wp(px + 0.035 + j(0.003), y, kSafeZ, +1, 0.015));
      w.push_back(wp(px + 0.035, y, kLeverZ + 0.06, +1, 0.006, 0, true));
      w.push_back(wp(px + 0.035, y, z, +1, 0.006, 0, true));
      w.push_back(wp(end + j(0.003), y, z, +1, 0.008));
      w.push_back(wp(end + 0.02, y, z, +1, 0.015));
      w.push_back(wp(end + 0.02, y, kSafeZ, +1, 0.02));
      break;
    }
    case kSlideCabinet: {
      // Come down left of the handle and push the door 0.46 m along x.
      const double x0 = kSlideHandleX + obj[kSliceOffset[kSlideCabinet]] - kFingerHalfX - 0.012;
      const double y = kSlideY + j(0.005), z = kSlideZ + j(0.005);
      w.push_back(wp(x0, y, kSafeZ, +1, 0.015));
      w.push_back(wp(x0, y, z + 0.12, +1, 0.006, 0, true));
      w.push_back(wp(x0, y, z, +1, 0.006, 0, true));
      w.push_back(wp(kSlideHandleX + 0.46 - kFingerHalfX + j(0.005), y, z, +1, 0.01));
      w.push_back(wp(kSlideHandleX + 0.42, y - 0.05, z, +1, 0.015));
      w.push_back(wp(kSlideHandleX + 0.42, y - 0.05, kSafeZ, +1, 0.02));
      break;
    }
    case kMicrowave: {
      // Hook a closed hand into the gap behind the handle, pull the door along its arc to
      // about -1.2 rad, lift out of the gap.
      const double a0 = obj[kSliceOffset[kMicrowave]];
      const auto h0 = hook_point(a0);
      const double z = kHookZ + j(0.004);
      w.push_back(wp(h0[0], h0[1], kSafeZ, +1, 0.012));
      w.push_back(wp(h0[0], h0[1], 1.05, +1, 0.005, 0, true));  // just above the door
      w.push_back(wp(h0[0], h0[1], z, +1, 0.006, 0, true));
      const double a_end = -1.2 + j(0.05);
      for (double a = a0 - 0.1; a > a_end; a -= 0.1) {
        const auto h = hook_point(a);
        w.push_back(wp(h[0], h[1], z, +1, 0.015));
      }
      const auto he = hook_point(a_end);
      w.push_back(wp(he[0], he[1], z, +1, 0.01));
      w.push_back(wp(he[0], he[1], kSafeZ, +1, 0.02));
      break;
    }
    case kKettle: {
      // Open, come down over the handle bar, grasp, lift, carry to the top burner, put it
      // down, let go, go up.
      const int o = kSliceOffset[kKettle];
      const double kx = obj[o], ky = obj[o + 1], kz = obj[o + 2];
      const auto& g = goal_values();
      const double gx = g[o] + j(0.01), gy = g[o + 1] + j(0.01), gz = g[o + 2];
      const double grasp_dz = kHandleAbove - 0.005 + j(0.002);
      w.push_back(wp(kx, ky, kSafeZ, -1, 0.012));
      w.push_back(wp(kx, ky, kz + grasp_dz, -1, 0.005, 0, true));
      w.push_back(wp(kx, ky, kz + grasp_dz, +1, 0.01, 5));
      w.push_back(wp(kx, ky, kSafeZ, +1, 0.02));
      w.push_back(wp(gx, gy, kSafeZ, +1, 0.015));
      w.push_back(wp(gx, gy, gz + grasp_dz + 0.004, +1, 0.006));
      w.push_back(wp(gx, gy, gz + grasp_dz + 0.004, -1, 0.01, 5));
      w.push_back(wp(gx, gy, kSafeZ, -1, 0.02));
      break;
    }
    default:
      throw std::invalid_argument("kitchen demos: bad element " + std::to_string(e));
  }
  return w;
}

}  // namespace

const Variant& variant_by_name(const std::string& name) {
  static const Variant vs[] = {
      {"complete", "kitchen", 17}, {"partial", "kitchen", 551}, {"mixed", "kitchen_mixed", 551}};
  for (const auto& v : vs)
    if (v.name == name) return v;
  throw std::invalid_argument("unknown kitchen variant '" + name +
                              "' (complete, partial or mixed)");
}

Demo make_demo(const std::string& task, const std::vector<int>& plan, const Style& style,
               uint64_t seed, int max_steps) {
  for (int e : plan)
    if (e < 0 || e >= kNumElements)
      throw std::invalid_argument("kitchen demos: bad element in plan");
  Rng rng(seed ^ 0x6b69746368656eull);  // the controller's own stream ("kitchen")
  EnvOptions opt;
  opt.max_episode_steps = max_steps;
  KitchenEnv env(task, opt);
  std::vector<float> obs = env.reset(seed);
  Demo d;
  d.obs_dim = kObsDim;
  d.action_dim = kActionDim;
  d.seed = seed;
  d.attempts = 1;
  double ou[3] = {0, 0, 0};
  std::size_t next = 0;  // index into plan
  std::vector<Waypoint> wps;
  std::size_t wi = 0;
  int in_wp = 0, held = 0, pause = 0, tail = -1;
  bool ended = false;
  while (!ended && d.num_steps < max_steps) {
    if (wi >= wps.size() && next < plan.size()) {  // the next subtask's waypoints
      wps = plan_subtask(plan[next++], env, rng);
      wi = 0;
      in_wp = held = 0;
    }
    if (wi >= wps.size() && tail < 0) tail = rng.integer(3, 8);  // plan done: idle a little
    const auto eef = env.eef();
    float a[kActionDim] = {0, 0, 0, 1};
    if (wi < wps.size()) {
      const Waypoint& w = wps[wi];
      double err = 0;
      for (int k = 0; k < 3; ++k) err += (w.p[k] - eef[k]) * (w.p[k] - eef[k]);
      err = std::sqrt(err);
      const bool reached = err < w.tol;
      if (pause == 0 && style.hesitate > 0 && rng.chance(style.hesitate)) pause = rng.integer(2, 6);
      if (pause > 0) {
        --pause;  // a hesitation: the hand stops, the fingers keep their command
      } else {
        for (int k = 0; k < 3; ++k) {
          // Ornstein-Uhlenbeck wobble, smooth in time like a hand's; none while holding.
          ou[k] = 0.8 * ou[k] + style.noise * rng.normal();
          const double wobble = reached ? 0.0 : w.precise ? 0.25 * ou[k] : ou[k];
          const double cmd = style.gain * (w.p[k] - eef[k]) / kPosScale + wobble;
          a[k] = static_cast<float>(std::clamp(cmd, -style.speed, style.speed));
        }
      }
      a[3] = static_cast<float>(w.grip);
      ++in_wp;
      if (reached) ++held;
      if ((reached && held > w.hold) || in_wp >= w.max_steps) {
        ++wi;
        in_wp = held = 0;
      }
    } else {
      a[3] = wps.empty() ? 1.f : static_cast<float>(wps.back().grip);
      if (tail-- <= 0) break;
    }
    const StepResult r = d.step_and_record(env, obs.data(), a);
    obs = r.obs;
    ended = r.terminated || r.truncated;
  }
  d.subtasks = env.completion_order();
  d.targets_completed = env.targets_completed();
  d.success = d.targets_completed == 4;
  for (std::size_t i = 0; i < d.subtasks.size(); ++i)
    d.label += (i ? "-" : "") + element_labels()[static_cast<std::size_t>(d.subtasks[i])];
  if (d.label.empty()) d.label = "none";
  return d;
}

std::vector<std::vector<int>> make_plans(const std::string& variant, int episodes, uint64_t seed) {
  const Variant& v = variant_by_name(variant);
  if (episodes < 1) throw std::invalid_argument("kitchen demos: episodes must be >= 1");
  const auto targets = targets_of(v.task);
  std::vector<int> others;
  for (int e = 0; e < kNumElements; ++e)
    if (std::find(targets.begin(), targets.end(), e) == targets.end()) others.push_back(e);
  Rng rng(seed ^ 0x706c616e73ull);  // "plans"
  std::vector<std::vector<int>> plans;
  if (v.name == "complete") {
    for (int i = 0; i < episodes; ++i)
      plans.push_back({kMicrowave, kKettle, kLightSwitch, kSlideCabinet});
    return plans;
  }
  // How many targets each play demonstration solves, in D4RL's proportions (paper appendix:
  // partial 17 / 215 / 237 / 82 of 551 solve 4 / 3 / 2 / 1; mixed 0 / 233 / 237 / 81),
  // assigned by largest remainder so that any set size keeps them.
  const std::vector<int> share =
      v.name == "partial" ? std::vector<int>{82, 237, 215, 17} : std::vector<int>{81, 237, 233, 0};
  std::vector<int> counts(4, 0);
  int total = 0;
  for (int s : share) total += s;
  int assigned = 0;
  std::vector<std::pair<double, int>> rem;
  for (int k = 0; k < 4; ++k) {
    const double exact = static_cast<double>(episodes) * share[k] / total;
    counts[k] = static_cast<int>(std::floor(exact));
    assigned += counts[k];
    rem.push_back({exact - counts[k], k});
  }
  std::sort(rem.begin(), rem.end(), [](auto& a, auto& b) {
    return a.first > b.first || (a.first == b.first && a.second > b.second);
  });
  for (int i = 0; assigned < episodes; ++i, ++assigned)
    ++counts[rem[static_cast<std::size_t>(i) % 4].second];
  std::vector<int> n_targets;
  for (int k = 0; k < 4; ++k)
    for (int i = 0; i < counts[k]; ++i) n_targets.push_back(k + 1);
  // Shuffle which episode gets which count (Fisher-Yates with the library-independent Rng).
  for (int i = static_cast<int>(n_targets.size()) - 1; i > 0; --i)
    std::swap(n_targets[i], n_targets[rng.integer(0, i)]);
  for (int n : n_targets) {
    std::vector<int> t(targets.begin(), targets.end()), o = others;
    for (int i = 3; i > 0; --i) std::swap(t[i], t[rng.integer(0, i)]);
    for (int i = static_cast<int>(o.size()) - 1; i > 0; --i) std::swap(o[i], o[rng.integer(0, i)]);
    // Play data: about four subtasks per episode; the non-targets fill up to four (and
    // one in three demonstrations of three targets adds one as well).
    std::vector<int> plan(t.begin(), t.begin() + n);
    int extra = std::min<int>(static_cast<int>(o.size()), 4 - n);
    if (n == 3 && rng.chance(0.67)) extra = 0;
    if (n == 4) extra = 0;
    for (int i = 0; i < extra; ++i) plan.push_back(o[static_cast<std::size_t>(i)]);
    for (int i = static_cast<int>(plan.size()) - 1; i > 0; --i)
      std::swap(plan[i], plan[rng.integer(0, i)]);
    plans.push_back(plan);
  }
  return plans;
}

std::vector<Demo> make_demos(const std::string& variant, int episodes, uint64_t seed) {
  const Variant& v = variant_by_name(variant);
  const auto plans = make_plans(variant, episodes, seed);
  std::vector<Demo> out;
  out.reserve(plans.size());
  for (std::size_t i = 0; i < plans.size(); ++i) {
    Rng srng(derive_seed(seed, i, 1000));
    Style s;
    s.speed = srng.uniform(0.75, 1.0);
    s.gain = srng.uniform(0.7, 1.0);
    s.noise = srng.uniform(0.01, 0.08);
    s.hesitate = srng.chance(0.3) ? srng.uniform(0.005, 0.03) : 0.0;
    Demo d;
    bool ok = false;
    int attempt = 0;
    for (; attempt < 20 && !ok; ++attempt) {
      d = make_demo(v.task, plans[i], s, derive_seed(seed, i, static_cast<uint64_t>(attempt)));
      ok = d.subtasks == plans[i];
    }
    if (!ok)
      throw std::runtime_error("kitchen demos: episode " + std::to_string(i) +
                               " missed its plan in 20 attempts");
    d.attempts = attempt;
    out.push_back(std::move(d));
  }
  return out;
}

}  // namespace dia::models::kitchen
