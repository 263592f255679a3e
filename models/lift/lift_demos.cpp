#include "models/lift/lift_demos.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <mujoco/mujoco.h>

#include "models/env.h"
#include "models/lift/lift_env.h"
#include "models/rng.h"

namespace dia::models::lift {

namespace {

// What distinguishes the six "humans". speed: the largest normalised action they use;
// gain: how hard they correct an error; smooth: low-pass on their actions (0 = none);
// noise: OU-noise size on the motion; hesitate: chance per step of a pause; pause: its
// length range; fail_first: chance that the first grasp is made too high and slips;
// sloppy: alignment tolerance before they descend.
struct Profile {
  const char* name;
  double speed, gain, smooth, noise, hesitate;
  int pause_min, pause_max;
  double fail_first, sloppy;
  double hover_lo, hover_hi;
};
constexpr Profile kProfiles[kNumProfiles] = {
    {"expert", 1.0, 1.0, 0.0, 0.02, 0.0, 0, 0, 0.0, 0.004, 0.03, 0.05},
    {"proficient", 0.7, 0.8, 0.3, 0.04, 0.01, 2, 4, 0.05, 0.005, 0.04, 0.07},
    {"careful", 0.35, 0.6, 0.5, 0.03, 0.02, 3, 8, 0.0, 0.003, 0.06, 0.10},
    {"hesitant", 0.5, 0.7, 0.4, 0.05, 0.08, 4, 12, 0.1, 0.005, 0.05, 0.09},
    {"shaky", 0.6, 0.9, 0.1, 0.15, 0.02, 2, 5, 0.2, 0.008, 0.04, 0.08},
    {"novice", 0.3, 0.5, 0.6, 0.10, 0.06, 5, 15, 0.8, 0.008, 0.06, 0.12},
};

double yaw_of_xyzw(const float* q) {
  const double x = q[0], y = q[1], z = q[2], w = q[3];
  return std::atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
}

double wrap(double a) {  // to (-pi, pi]
  while (a > M_PI) a -= 2 * M_PI;
  while (a <= -M_PI) a += 2 * M_PI;
  return a;
}

enum class Phase { kApproach, kDescend, kClose, kLift, kRelease };

}  // namespace

const std::array<std::string, kNumProfiles>& profile_names() {
  static const std::array<std::string, kNumProfiles> names = [] {
    std::array<std::string, kNumProfiles> n;
    for (int i = 0; i < kNumProfiles; ++i) n[static_cast<std::size_t>(i)] = kProfiles[i].name;
    return n;
  }();
  return names;
}

Demo make_demo(int profile, uint64_t seed, int max_steps) {
  if (profile < 0 || profile >= kNumProfiles) throw std::invalid_argument("lift: profile must be 0..5");
  const Profile& P = kProfiles[profile];
  Rng rng(seed);
  EnvOptions opt;
  opt.max_episode_steps = max_steps;
  LiftEnv env(opt);
  std::vector<float> obs = env.reset(seed);

  Demo d;
  d.obs_dim = kObsDim;
  d.action_dim = kActionDim;
  d.profile = profile;
  d.label = P.name;
  d.seed = seed;
  d.attempts = 1;

  Phase phase = Phase::kApproach;
  bool bad_grasp = rng.chance(P.fail_first);  // this attempt closes too high
  double hover = rng.uniform(P.hover_lo, P.hover_hi);
  double grasp_dz = rng.uniform(0.0, 0.004);
  const double lift_to = rng.uniform(0.07, 0.12);  // how high above the table they lift
  const int extra = rng.integer(5, 15);             // steps held up after success
  int phase_steps = 0, pause_left = 0, after_success = 0;
  double ou[3] = {0, 0, 0};
  float prev[kActionDim] = {0, 0, 0, 0, 0, 0, -1};

  for (int t = 0; t < max_steps; ++t) {
    const float* eef = obs.data() + kEefPos;
    const float* cube = obs.data() + kCubePos;
    const double cube_yaw = yaw_of_xyzw(obs.data() + kCubeQuat);
    const double eef_yaw = yaw_of_xyzw(obs.data() + kEefQuat);
    // The cube looks the same every quarter turn: aim for the nearest equivalent yaw.
    double yaw_err = wrap(cube_yaw - eef_yaw);
    yaw_err = yaw_err - (M_PI / 2) * std::round(yaw_err / (M_PI / 2));

    double target[3] = {eef[0], eef[1], eef[2]};
    double grip = -1;  // open
    const double xy_err = std::hypot(cube[0] - eef[0], cube[1] - eef[1]);
    ++phase_steps;
    switch (phase) {
      case Phase::kApproach:
        target[0] = cube[0];
        target[1] = cube[1];
        target[2] = cube[2] + hover;
        if (xy_err < P.sloppy && std::fabs(eef[2] - target[2]) < 0.015 && std::fabs(yaw_err) < 0.08) {
          phase = Phase::kDescend;
          phase_steps = 0;
        }
        break;
      case Phase::kDescend:
        target[0] = cube[0];
        target[1] = cube[1];
        target[2] = cube[2] + (bad_grasp ? env.cube_half_size() * 1.7 : grasp_dz);
        if (std::fabs(eef[2] - target[2]) < 0.004 || phase_steps > 60) {
          phase = Phase::kClose;
          phase_steps = 0;
        }
        break;
      case Phase::kClose:
        grip = 1;  // the hand holds still while the fingers close (see `hold` below)
        if (phase_steps >= 4) {
          phase = Phase::kLift;
          phase_steps = 0;
        }
        break;
      case Phase::kLift:
        grip = 1;
        target[2] = kTableTop + lift_to + env.cube_half_size();
        // A failed grasp shows as the hand rising without the cube.
        if (eef[2] - cube[2] > 0.03) {
          phase = Phase::kRelease;
          phase_steps = 0;
        }
        break;
      case Phase::kRelease:  // open, back up, and try again properly
        grip = -1;
        target[2] = cube[2] + hover + 0.03;
        if (phase_steps >= 6) {
          phase = Phase::kApproach;
          phase_steps = 0;
          bad_grasp = rng.chance(P.fail_first * 0.2);
          hover = rng.uniform(P.hover_lo, P.hover_hi);
          grasp_dz = rng.uniform(0.0, 0.004);
          ++d.attempts;
        }
        break;
    }

    float a[kActionDim] = {0, 0, 0, 0, 0, 0, static_cast<float>(grip)};
    const bool hold = phase == Phase::kClose;
    if (pause_left == 0 && P.hesitate > 0 && rng.chance(P.hesitate) && phase != Phase::kClose) {
      pause_left = rng.integer(P.pause_min, P.pause_max);
    }
    if (pause_left > 0) {
      --pause_left;  // a hesitation: the hand stops (the gripper command stays)
    } else if (!hold) {
      for (int k = 0; k < 3; ++k) {
        // Ornstein-Uhlenbeck noise: wobble that is smooth in time, like a hand's.
        ou[k] = 0.8 * ou[k] + P.noise * rng.normal();
        const double cmd = P.gain * (target[k] - eef[k]) / kPosScale + ou[k];
        a[k] = static_cast<float>(std::clamp(cmd, -P.speed, P.speed));
      }
      // Rotation: turn about z towards the cube's yaw, and keep the hand upright (contacts
      // can tip it, and the pose servo holds whatever orientation it is in).
      a[5] = static_cast<float>(std::clamp(P.gain * yaw_err / kRotScale, -P.speed, P.speed));
      const float* q = obs.data() + kEefQuat;
      mjtNum cur[4] = {q[3], q[0], q[1], q[2]};
      mjtNum up[4] = {std::cos(eef_yaw / 2), 0, 0, std::sin(eef_yaw / 2)};
      mjtNum err_local[3], err_world[3];
      mju_subQuat(err_local, up, cur);
      mju_rotVecQuat(err_world, err_local, cur);
      for (int k = 0; k < 2; ++k) {
        a[3 + k] = static_cast<float>(std::clamp(err_world[k] / kRotScale, -1.0, 1.0));
      }
    }
    for (int k = 0; k < 6; ++k) a[k] = static_cast<float>(P.smooth * prev[k] + (1 - P.smooth) * a[k]);
    std::copy(a, a + kActionDim, prev);

    const StepResult r = d.step_and_record(env, obs.data(), a);
    obs = r.obs;
    // The demonstrator stops once the cube has stayed up for `extra` steps in a row.
    after_success = r.info.success ? after_success + 1 : 0;
    d.success = r.info.success;
    if (after_success >= extra) break;
  }
  return d;
}

std::vector<Demo> make_demos(int episodes, uint64_t seed) {
  if (episodes < 1) throw std::invalid_argument("lift demos: episodes must be >= 1");
  std::vector<Demo> out;
  out.reserve(static_cast<std::size_t>(episodes));
  for (int i = 0; i < episodes; ++i) {
    out.push_back(make_demo(i % kNumProfiles, derive_seed(seed, static_cast<uint64_t>(i), 0)));
  }
  return out;
}

}  // namespace dia::models::lift
