#include "models/arms/dls_ik.h"

#include <algorithm>
#include <cmath>

#include "models/arms/dense.h"

namespace dia::models::panda {

std::array<double, kArmJoints> dls_step(const mjModel* m, const mjData* d, PandaArm& arm,
                                        const std::array<double, 3>& target, const double* R,
                                        const IkOptions& o) {
  double J[6 * kArmJoints];
  arm.tcp_jacobian(m, d, J);
  const Pose tcp = arm.tcp_pose(d);
  const int rows = R != nullptr ? 6 : 3;
  double e[6];
  for (int k = 0; k < 3; ++k) e[k] = target[k] - tcp.p[k];
  if (R != nullptr) {
    const auto w = dense::orientation_error(R, tcp.R.data());
    for (int k = 0; k < 3; ++k) {
      e[3 + k] = o.rotation_weight * w[k];
      for (int j = 0; j < kArmJoints; ++j) J[(3 + k) * kArmJoints + j] *= o.rotation_weight;
    }
  }
  // A = J J^T + lambda^2 I (rows x rows), solve A y = e, dq = J^T y.
  double A[36], y[6];
  for (int i = 0; i < rows; ++i) {
    for (int k = 0; k < rows; ++k) {
      double s = 0;
      for (int j = 0; j < kArmJoints; ++j) s += J[i * kArmJoints + j] * J[k * kArmJoints + j];
      A[i * rows + k] = s + (i == k ? o.damping * o.damping : 0.0);
    }
    y[i] = e[i];
  }
  dense::cholesky(A, rows);
  dense::cholesky_solve(A, rows, y, 1);
  std::array<double, kArmJoints> dq{};
  for (int j = 0; j < kArmJoints; ++j) {
    double s = 0;
    for (int i = 0; i < rows; ++i) s += J[i * kArmJoints + j] * y[i];
    dq[j] = std::clamp(s, -o.max_step, o.max_step);
  }
  return dq;
}

std::array<double, kJoints> solve_ik(const mjModel* m, mjData* scratch, PandaArm& arm,
                                     const std::array<double, kJoints>& q0,
                                     const std::array<double, 3>& target, const double* R,
                                     double* err, const IkOptions& o) {
  std::array<double, kJoints> q = q0;
  for (int j = 0; j < kJoints; ++j) scratch->qpos[arm.qpos(j)] = q[j];
  mj_kinematics(m, scratch);
  mj_comPos(m, scratch);
  for (int it = 0; it < o.iterations; ++it) {
    const auto dq = dls_step(m, scratch, arm, target, R, o);
    double n = 0;
    for (int j = 0; j < kArmJoints; ++j) {
      q[j] = std::clamp(q[j] + dq[j], arm.range_lo(j), arm.range_hi(j));
      scratch->qpos[arm.qpos(j)] = q[j];
      n = std::max(n, std::abs(dq[j]));
    }
    mj_kinematics(m, scratch);
    mj_comPos(m, scratch);
    if (n < 1e-7) break;
  }
  const Pose tcp = arm.tcp_pose(scratch);
  double s = 0;
  for (int k = 0; k < 3; ++k) s += (tcp.p[k] - target[k]) * (tcp.p[k] - target[k]);
  *err = std::sqrt(s);
  return q;
}

}  // namespace dia::models::panda
