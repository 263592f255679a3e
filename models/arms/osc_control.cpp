#include "models/arms/osc_control.h"

#include <algorithm>
#include <cmath>

#include "models/arms/dense.h"

namespace dia::models::panda {

namespace {
constexpr int n = kArmJoints;
}

OscController::OscController(PandaArm* arm, OscGains g) : arm_(arm), gains_(g) {}

void OscController::set_delta_goal(const mjData* d, const double* action6) {
  double a[6];
  for (int k = 0; k < 6; ++k) a[k] = std::clamp(action6[k], -1.0, 1.0);
  const Pose tcp = arm_->tcp_pose(d), base = arm_->base_pose(d);
  // Base-frame deltas into the world frame: dp_w = R_base dp, rotvec_w = R_base rotvec.
  double dp[3], rv[3];
  for (int i = 0; i < 3; ++i) {
    dp[i] = rv[i] = 0;
    for (int k = 0; k < 3; ++k) {
      dp[i] += base.R[3 * i + k] * a[k] * gains_.max_dpos;
      rv[i] += base.R[3 * i + k] * a[3 + k] * gains_.max_drot;
    }
  }
  Pose g;
  for (int i = 0; i < 3; ++i) g.p[i] = tcp.p[i] + dp[i];
  const auto dR = dense::rotation_from_axis_angle(rv);
  g.R = dense::mul3(dR.data(), tcp.R.data());
  goal_ = g;
}

void OscController::apply(const mjModel* m, mjData* d) {
  arm_->tcp_jacobian(m, d, J_.data());
  arm_->arm_mass_matrix(m, d, M_.data());
  L_ = M_;
  if (!dense::cholesky(L_.data(), n)) {
    // The arm's inertia is always positive definite; if MuJoCo's state is broken, hold.
    compensate_bias(*arm_, d);
    return;
  }
  // X = M^-1 J^T (7 x 6).
  for (int i = 0; i < n; ++i)
    for (int r = 0; r < 6; ++r) X_[i * 6 + r] = J_[r * n + i];
  dense::cholesky_solve(L_.data(), n, X_.data(), 6);
  // Lambda^-1 = J M^-1 J^T (6 x 6).
  double Li[36];
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) {
      double s = 0;
      for (int i = 0; i < n; ++i) s += J_[r * n + i] * X_[i * 6 + c];
      Li[r * 6 + c] = s;
    }
  // The pose error and the TCP velocity.
  const Pose tcp = arm_->tcp_pose(d);
  double qd[n], q[n];
  for (int i = 0; i < n; ++i) {
    qd[i] = d->qvel[arm_->dof(i)];
    q[i] = d->qpos[arm_->qpos(i)];
  }
  double vel[6] = {0, 0, 0, 0, 0, 0};
  for (int r = 0; r < 6; ++r)
    for (int i = 0; i < n; ++i) vel[r] += J_[r * n + i] * qd[i];
  const auto e_ori = dense::orientation_error(goal_.R.data(), tcp.R.data());
  const double kp = gains_.kp, kd = 2 * std::sqrt(kp) * gains_.damping_ratio;
  double desired[6];
  for (int k = 0; k < 3; ++k) {
    desired[k] = kp * (goal_.p[k] - tcp.p[k]) - kd * vel[k];
    desired[3 + k] = kp * e_ori[k] - kd * vel[3 + k];
  }
  // robosuite's uncouple_pos_ori: each block's own inertia, singular directions zeroed.
  // Otherwise (or if that fails) the full Lambda applied to the 6-D command.
  double wrench[6];
  double Lf[36];
  std::copy(Li, Li + 36, Lf);
  const bool full_rank = dense::cholesky(Lf, 6);
  if (gains_.uncouple_pos_ori || !full_rank) {
    double Lp_inv[9], Lo_inv[9], Lp[9], Lo[9];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        Lp_inv[r * 3 + c] = Li[r * 6 + c];
        Lo_inv[r * 3 + c] = Li[(r + 3) * 6 + c + 3];
      }
    dense::pinv_sym3(Lp_inv, gains_.singular_eigenvalue, Lp);
    dense::pinv_sym3(Lo_inv, gains_.singular_eigenvalue, Lo);
    for (int r = 0; r < 3; ++r) {
      wrench[r] = wrench[r + 3] = 0;
      for (int c = 0; c < 3; ++c) {
        wrench[r] += Lp[r * 3 + c] * desired[c];
        wrench[r + 3] += Lo[r * 3 + c] * desired[c + 3];
      }
    }
  } else {
    std::copy(desired, desired + 6, wrench);
    dense::cholesky_solve(Lf, 6, wrench, 1);
  }
  double tau[n];
  for (int i = 0; i < n; ++i) {
    tau[i] = d->qfrc_bias[arm_->dof(i)];
    for (int r = 0; r < 6; ++r) tau[i] += J_[r * n + i] * wrench[r];
  }
  // Null space: N^T M (kp_null (q_rest - q) - kd_null dq), N = I - Jbar J with
  // Jbar = M^-1 J^T Lambda_full (J has full row rank away from singularities; without it
  // the posture term is skipped).
  if (full_rank) {
    const double kpn = gains_.kp_null, kdn = 2 * std::sqrt(kpn);
    double acc[n], pose_tau[n];
    for (int i = 0; i < n; ++i) acc[i] = kpn * (rest_[i] - q[i]) - kdn * qd[i];
    for (int i = 0; i < n; ++i) {
      pose_tau[i] = 0;
      for (int j = 0; j < n; ++j) pose_tau[i] += M_[i * n + j] * acc[j];
    }
    // N^T x = x - J^T Lambda (X^T x)... with Jbar^T = Lambda X^T: N^T x = x - J^T (Lambda (X^T x)).
    double y[6];
    for (int r = 0; r < 6; ++r) {
      y[r] = 0;
      for (int i = 0; i < n; ++i) y[r] += X_[i * 6 + r] * pose_tau[i];
    }
    double Ly[6];
    std::copy(y, y + 6, Ly);
    dense::cholesky_solve(Lf, 6, Ly, 1);  // Lambda y = (J M^-1 J^T)^-1 y
    for (int i = 0; i < n; ++i) {
      double s = pose_tau[i];
      for (int r = 0; r < 6; ++r) s -= J_[r * n + i] * Ly[r];
      tau[i] += s;
    }
  }
  for (int i = 0; i < n; ++i)
    d->qfrc_applied[arm_->dof(i)] = std::clamp(tau[i], -kTauMax[i], kTauMax[i]);
}

}  // namespace dia::models::panda
