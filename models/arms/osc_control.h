// Operational-space control of the Panda's TCP as robosuite's OSC_POSE runs it for the
// robomimic tasks (models/README.md "Operational-space control"): a delta action (dx, dy,
// dz, ax, ay, az) in [-1, 1] sets, once per 20 Hz control step, the goal pose = the current
// TCP pose moved by +-0.05 m and rotated by an axis-angle of up to 0.5 rad (base frame);
// every substep the controller computes
//   tau = J^T [Lambda_pos (kp e_pos - kd v); Lambda_ori (kp e_ori - kd w)] + bias
//         + N^T M (kp_null (q_rest - q) - kd_null dq)
// with kp 150, kd = 2 sqrt(kp) (damping ratio 1), Lambda = (J M^-1 J^T)^-1 per block (its
// pseudo-inverse zeroes eigenvalues below 2.5e-4; or the full Lambda, OscGains), the
// dynamically consistent null-space
// projector N = I - M^-1 J^T Lambda J, kp_null 10 towards the rest posture, and clips the
// torques to Franka's limits.
#pragma once

#include <mujoco/mujoco.h>

#include <array>

#include "models/arms/panda_arm.h"

namespace dia::models::panda {

struct OscGains {
  double kp = 150.0;
  double damping_ratio = 1.0;
  double kp_null = 10.0;
  double max_dpos = 0.05;   // m per unit action
  double max_drot = 0.5;    // rad per unit action
  double singular_eigenvalue = 2.5e-4;
  // robosuite's uncouple_pos_ori (its default, true): each block of the wrench gets its
  // own inertia, Lambda_pos and Lambda_ori; false: the full Lambda, which makes the TCP's
  // closed loop the critically damped one the gains describe (models/README.md).
  bool uncouple_pos_ori = true;
};

class OscController {
 public:
  explicit OscController(PandaArm* arm, OscGains g = {});

  // The null-space posture (robosuite: the joint positions at reset).
  void set_rest_posture(const std::array<double, kArmJoints>& q) { rest_ = q; }
  // The goal in the world frame.
  void set_goal(const Pose& goal) { goal_ = goal; }
  // robosuite's delta input: the 6 values are clipped to [-1, 1], scaled, and applied to
  // the current TCP pose (read from d's last kinematics), expressed in the arm's base frame.
  void set_delta_goal(const mjData* d, const double* action6);
  const Pose& goal() const { return goal_; }

  // One substep (after mj_step1, before mj_step2): writes the 7 arm torques into
  // d->qfrc_applied (the fingers are not touched).
  void apply(const mjModel* m, mjData* d);

 private:
  PandaArm* arm_;
  OscGains gains_;
  Pose goal_;
  std::array<double, kArmJoints> rest_{};
  // Scratch, sized once.
  std::array<double, 6 * kArmJoints> J_{}, X_{};  // J and M^-1 J^T (stored 7 x 6)
  std::array<double, kArmJoints * kArmJoints> M_{}, L_{};
};

}  // namespace dia::models::panda
