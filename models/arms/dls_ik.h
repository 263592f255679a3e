// Damped-least-squares inverse kinematics of the Panda's TCP over MuJoCo's Jacobian
// (models/README.md "Kitchen on the arm"): dq = J^T (J J^T + lambda^2 I)^-1 e, where e is
// the TCP's position error (3) and, if an orientation is asked for, its axis-angle error
// (3, weighted). Used by the Kitchen tests to script joint-space motions and by
// demonstrators that drive the arm.
#pragma once

#include <mujoco/mujoco.h>

#include <array>

#include "models/arms/panda_arm.h"

namespace dia::models::panda {

struct IkOptions {
  double damping = 0.05;          // lambda (m)
  double rotation_weight = 0.3;   // m per rad in the error (0: position only)
  double max_step = 0.2;          // rad per joint per iteration
  int iterations = 200;
  double tolerance = 1e-4;        // m (and rad x rotation_weight)
};

// One DLS step at the state of `d` (kinematics current): the arm joints' change that
// moves the TCP towards `target` (position; orientation too when `R` is non-null).
std::array<double, kArmJoints> dls_step(const mjModel* m, const mjData* d, PandaArm& arm,
                                        const std::array<double, 3>& target, const double* R,
                                        const IkOptions& o = {});

// Iterates dls_step on a scratch copy `scratch` (its qpos is overwritten) from `q0`; the arm
// joints are kept inside their ranges. Returns the solution (fingers as in q0) and writes
// the final TCP position error (m) into *err.
std::array<double, kJoints> solve_ik(const mjModel* m, mjData* scratch, PandaArm& arm,
                                     const std::array<double, kJoints>& q0,
                                     const std::array<double, 3>& target, const double* R,
                                     double* err, const IkOptions& o = {});

}  // namespace dia::models::panda
