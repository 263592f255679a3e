// Joint-velocity control of the Panda as D4RL's Franka Kitchen runs it (models/README.md
// "Joint-velocity control"): each env step, every joint (7 arm joints, 2 fingers) is given
// a velocity; D4RL turns it into a position target, the position the step started from plus
// velocity x step duration, clipped to the joint's range, and lets the simulation run the
// whole step towards it. Here the target is reached along a ramp (the reference moves at the
// commanded velocity and stops at the target or the joint's range), tracked every substep
// by a computed-torque PD over MuJoCo's mass matrix and bias forces; the fingers by a
// force-limited position servo (the Franka Hand's 70 N).
#pragma once

#include <mujoco/mujoco.h>

#include <array>

#include "models/arms/panda_arm.h"

namespace dia::models::panda {

struct JointVelocityGains {
  double omega = 40.0;           // arm: critically damped PD bandwidth (rad/s)
  double finger_kp = 1000.0;     // fingers: N/m, force limited to kGraspForce
};

class JointVelocityController {
 public:
  explicit JointVelocityController(PandaArm* arm, JointVelocityGains g = {});

  // Starts an env step: `start` (9 positions: D4RL uses the last observation's), `velocity`
  // (9 values, rad/s for the arm, m/s for the fingers) and the step's duration (s). Arm
  // velocities are clipped to Franka's limits (kDqMax); the targets to the joint ranges.
  void command(const double* start, const double* velocity, double duration);

  // One substep (after mj_step1, before mj_step2) whose state is `t` seconds into the step
  // (substep s of the step: t = s x timestep): writes the 9 joints' torques / forces into
  // d->qfrc_applied.
  void apply(const mjModel* m, mjData* d, double t);

  // The reference position and velocity of joint j at time t into the step.
  double reference(int j, double t) const;
  double reference_velocity(int j, double t) const;
  // Where the step's references end (the D4RL position targets).
  const std::array<double, kJoints>& target() const { return target_; }
  const std::array<double, kJoints>& velocity() const { return velocity_; }

 private:
  PandaArm* arm_;
  JointVelocityGains gains_;
  std::array<double, kJoints> start_{}, velocity_{}, target_{};
  double duration_ = 0;
  std::array<double, kArmJoints * kArmJoints> M_{};
};

}  // namespace dia::models::panda
