// The Panda inside a compiled scene (models/arms/panda.xml included by a task): where its
// joints, bodies and sites are, and what the controllers read from MuJoCo each substep
// (the TCP pose and Jacobian, the arm's block of the mass matrix). One PandaArm per env;
// it holds scratch buffers, so it is used by one thread at a time.
#pragma once

#include <mujoco/mujoco.h>

#include <array>
#include <vector>

#include "models/arms/panda_spec.h"
#include "models/mujoco_util.h"

namespace dia::models::panda {

// The arm on the floor at the origin (models/arms/bare_scene.xml), compiled once.
ModelPtr bare_model();
// The Panda's MJCF text, for scenes that include it as "panda.xml".
const char* panda_xml();

class PandaArm {
 public:
  // Finds the Panda's joints, bodies and sites in `m`; std::runtime_error if one is
  // missing or the joints are not hinge/slide joints in the chain's order.
  explicit PandaArm(const mjModel* m);

  // qpos / dof address of joint j (0..6 the arm, 7 and 8 the left and right finger).
  int qpos(int j) const { return qpos_[static_cast<std::size_t>(j)]; }
  int dof(int j) const { return dof_[static_cast<std::size_t>(j)]; }
  int tcp_site() const { return tcp_site_; }
  int base_body() const { return base_body_; }
  int hand_body() const { return hand_body_; }
  double range_lo(int j) const { return lo_[static_cast<std::size_t>(j)]; }
  double range_hi(int j) const { return hi_[static_cast<std::size_t>(j)]; }

  // The 9 joint positions / velocities.
  std::array<double, kJoints> positions(const mjData* d) const;
  std::array<double, kJoints> velocities(const mjData* d) const;
  // Sets the 9 joint positions (velocities zero) and runs mj_forward.
  void set_positions(const mjModel* m, mjData* d, const std::array<double, kJoints>& q) const;

  // World pose of the TCP site / of the arm's base (link 0), from the last kinematics pass.
  Pose tcp_pose(const mjData* d) const;
  Pose base_pose(const mjData* d) const;

  // The TCP's 6 x 7 Jacobian over the arm joints, world frame, row-major: rows 0-2 linear
  // velocity, rows 3-5 angular velocity. Needs positions from mj_step1 / mj_forward.
  void tcp_jacobian(const mjModel* m, const mjData* d, double* J);
  // The 7 x 7 arm block of the joint-space inertia (d->qM), row-major.
  void arm_mass_matrix(const mjModel* m, const mjData* d, double* M) const;

 private:
  std::array<int, kJoints> qpos_{}, dof_{};
  std::array<double, kJoints> lo_{}, hi_{};
  int tcp_site_ = -1, base_body_ = -1, hand_body_ = -1;
  std::vector<double> jacp_, jacr_;  // 3 x nv scratch
};

// Torques that only cancel MuJoCo's bias forces (gravity, Coriolis) on the 9 joints: the arm
// holds any still pose. Written into d->qfrc_applied; needs mj_step1 / mj_forward first.
void compensate_bias(const PandaArm& arm, mjData* d);

// Runs `n` substeps, calling control(s) between mj_step1 and mj_step2 of substep s (so it
// sees the positions, velocities, mass matrix and bias forces of that substep's state).
template <class Control>
void step_controlled(const mjModel* m, mjData* d, int n, Control&& control) {
  for (int s = 0; s < n; ++s) {
    mj_step1(m, d);
    control(s);
    mj_step2(m, d);
  }
}

}  // namespace dia::models::panda
