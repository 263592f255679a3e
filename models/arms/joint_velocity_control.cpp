#include "models/arms/joint_velocity_control.h"

#include <algorithm>
#include <cmath>

namespace dia::models::panda {

JointVelocityController::JointVelocityController(PandaArm* arm, JointVelocityGains g)
    : arm_(arm), gains_(g) {
  for (int j = 0; j < kJoints; ++j) start_[j] = target_[j] = 0;
}

void JointVelocityController::command(const double* start, const double* velocity, double duration) {
  duration_ = duration;
  for (int j = 0; j < kJoints; ++j) {
    double v = velocity[j];
    if (j < kArmJoints) v = std::clamp(v, -kDqMax[j], kDqMax[j]);
    const double lo = arm_->range_lo(j), hi = arm_->range_hi(j);
    start_[j] = std::clamp(start[j], lo, hi);
    velocity_[j] = v;
    target_[j] = std::clamp(start[j] + v * duration, lo, hi);
  }
}

double JointVelocityController::reference(int j, double t) const {
  const double s = std::clamp(t, 0.0, duration_);
  const double r = start_[j] + velocity_[j] * s;
  return velocity_[j] >= 0 ? std::min(r, target_[j]) : std::max(r, target_[j]);
}

double JointVelocityController::reference_velocity(int j, double t) const {
  if (t >= duration_) return 0;
  const double r = start_[j] + velocity_[j] * std::max(t, 0.0);
  const bool capped = velocity_[j] >= 0 ? r >= target_[j] : r <= target_[j];
  return capped ? 0 : velocity_[j];
}

void JointVelocityController::apply(const mjModel* m, mjData* d, double t) {
  // Arm: tau = M (kp e + kd de) + bias, the computed-torque law: every joint tracks its
  // reference like a critically damped second-order system whatever the arm's pose.
  const double kp = gains_.omega * gains_.omega, kd = 2 * gains_.omega;
  arm_->arm_mass_matrix(m, d, M_.data());
  double acc[kArmJoints];
  for (int j = 0; j < kArmJoints; ++j) {
    const double q = d->qpos[arm_->qpos(j)], qd = d->qvel[arm_->dof(j)];
    acc[j] = kp * (reference(j, t) - q) + kd * (reference_velocity(j, t) - qd);
  }
  for (int i = 0; i < kArmJoints; ++i) {
    double tau = d->qfrc_bias[arm_->dof(i)];
    for (int j = 0; j < kArmJoints; ++j) tau += M_[i * kArmJoints + j] * acc[j];
    d->qfrc_applied[arm_->dof(i)] = std::clamp(tau, -kTauMax[i], kTauMax[i]);
  }
  // Fingers: a stiff spring to the reference, capped at the hand's grasping force (the
  // finger joints' own damping, integrated implicitly by MuJoCo, damps it).
  for (int j = kArmJoints; j < kJoints; ++j) {
    const double f = gains_.finger_kp * (reference(j, t) - d->qpos[arm_->qpos(j)]) +
                     d->qfrc_bias[arm_->dof(j)];
    d->qfrc_applied[arm_->dof(j)] = std::clamp(f, -kGraspForce, kGraspForce);
  }
}

}  // namespace dia::models::panda
