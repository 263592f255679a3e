// The Panda's controllers (models/arms): the dense helpers they rely on, joint-velocity
// control as D4RL's Kitchen runs it (each step's velocities are tracked, the step ends at
// D4RL's position target), and robosuite's OSC_POSE (the delta semantics, and convergence
// to a commanded pose on the unloaded arm).
#include <gtest/gtest.h>

#include <cmath>

#include "models/arms/dense.h"
#include "models/arms/joint_velocity_control.h"
#include "models/arms/osc_control.h"
#include "models/arms/panda_arm.h"
#include "models/rng.h"

using namespace dia::models;
using namespace dia::models::panda;

namespace {

// Franka's "ready" pose (the elbow up, the hand pointing down), fingers half open.
const std::array<double, kJoints> kReady = {0, -0.785, 0, -2.356, 0, 1.571, 0.785, 0.02, 0.02};

double angle_between(const Pose& a, const Pose& b) {
  const auto e = dense::orientation_error(a.R.data(), b.R.data());
  return std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
}

double distance(const Pose& a, const Pose& b) {
  double s = 0;
  for (int k = 0; k < 3; ++k) s += (a.p[k] - b.p[k]) * (a.p[k] - b.p[k]);
  return std::sqrt(s);
}

}  // namespace

TEST(ArmDense, CholeskyEigenAndRotations) {
  Rng rng(3);
  // A random SPD 7 x 7 system.
  double B[49], A[49], L[49], x[7], b[7];
  for (double& v : B) v = rng.uniform(-1, 1);
  for (int i = 0; i < 7; ++i)
    for (int j = 0; j < 7; ++j) {
      A[i * 7 + j] = i == j ? 0.5 : 0.0;
      for (int k = 0; k < 7; ++k) A[i * 7 + j] += B[i * 7 + k] * B[j * 7 + k];
    }
  for (double& v : x) v = rng.uniform(-1, 1);
  for (int i = 0; i < 7; ++i) {
    b[i] = 0;
    for (int j = 0; j < 7; ++j) b[i] += A[i * 7 + j] * x[j];
  }
  std::copy(A, A + 49, L);
  ASSERT_TRUE(dense::cholesky(L, 7));
  dense::cholesky_solve(L, 7, b, 1);
  for (int i = 0; i < 7; ++i) EXPECT_NEAR(b[i], x[i], 1e-10);
  double notpd[4] = {1, 2, 2, 1};
  EXPECT_FALSE(dense::cholesky(notpd, 2));
  // Eigen-decomposition of a symmetric 3 x 3 and the thresholded pseudo-inverse.
  const double S[9] = {2, 0.5, -0.3, 0.5, 1, 0.2, -0.3, 0.2, 0.7};
  double w[3], V[9];
  dense::symmetric_eigen3(S, w, V);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += V[i * 3 + k] * w[k] * V[j * 3 + k];
      EXPECT_NEAR(s, S[i * 3 + j], 1e-12);
    }
  const double rank1[9] = {1, 0, 0, 0, 1e-6, 0, 0, 0, 0};
  double P[9];
  dense::pinv_sym3(rank1, 2.5e-4, P);
  EXPECT_NEAR(P[0], 1.0, 1e-12);
  EXPECT_EQ(P[4], 0.0);  // below the threshold: zeroed, not 1e6
  // Axis-angle round trips, including angles near pi.
  for (double th : {0.0, 1e-9, 0.3, 2.0, 3.14159}) {
    const double v[3] = {th * 0.6, -th * 0.8, 0.0};
    const auto R = dense::rotation_from_axis_angle(v);
    const auto back = dense::axis_angle_from_rotation(R.data());
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(back[k], v[k], 1e-6) << th;
  }
}

// Constant velocities within Franka's limits: after the first step's transient every step
// moves each joint by velocity x 80 ms, and the joint velocity mid-step is the commanded one.
TEST(JointVelocityControl, StepsMatchTheCommandedVelocity) {
  const ModelPtr m = bare_model();
  DataPtr d = make_data(m.get());
  PandaArm arm(m.get());
  JointVelocityController jv(&arm);
  arm.set_positions(m.get(), d.get(), kReady);
  const double v[kJoints] = {0.8, -0.5, 1.2, 0.9, -1.5, -1.0, 2.0, -0.1, -0.1};
  double worst_step = 0, worst_mid = 0;
  for (int step = 0; step < 6; ++step) {
    const auto q0 = arm.positions(d.get());
    jv.command(q0.data(), v, 0.08);
    step_controlled(m.get(), d.get(), 40, [&](int s) {
      jv.apply(m.get(), d.get(), s * 0.002);
      if (step >= 1 && s == 20)
        for (int j = 0; j < kArmJoints; ++j)
          worst_mid = std::max(worst_mid, std::fabs(d->qvel[arm.dof(j)] - v[j]));
    });
    const auto q1 = arm.positions(d.get());
    if (step >= 1)
      for (int j = 0; j < kArmJoints; ++j)
        worst_step = std::max(worst_step, std::fabs((q1[j] - q0[j]) / 0.08 - v[j]));
  }
  EXPECT_LT(worst_step, 0.02) << "rad/s over a step";
  EXPECT_LT(worst_mid, 0.02) << "rad/s mid-step";
  // The fingers closed at 0.1 m/s: 8 mm per step, down to their range's end.
  EXPECT_LT(d->qpos[arm.qpos(7)], 1e-3);
}

// D4RL's semantics: a step's targets are the start positions plus velocity x duration,
// clipped to the joint ranges, and random velocities end each step near them. The
// velocities random-walk within what a Panda can follow: each step changes a joint's by at
// most half of Franka's acceleration limit x 80 ms (the change is a jump at the step's
// start, which the PD turns into a brief peak acceleration; a jump of 2 rad/s on joint 2
// would need more than its 87 N m), around the ready pose.
TEST(JointVelocityControl, RandomStepsEndAtD4rlTargets) {
  const ModelPtr m = bare_model();
  DataPtr d = make_data(m.get());
  PandaArm arm(m.get());
  JointVelocityController jv(&arm);
  arm.set_positions(m.get(), d.get(), kReady);
  Rng rng(11);
  double worst = 0;
  double v[kJoints] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  for (int step = 0; step < 50; ++step) {
    const auto q0 = arm.positions(d.get());
    for (int j = 0; j < kJoints; ++j) {
      const double dv = j < kArmJoints ? 0.5 * kDdqMax[j] * 0.08 : 0.05;
      v[j] = std::clamp(v[j] + rng.uniform(-dv, dv), -1.0, 1.0);
      // Stay within 0.6 rad of the ready pose (and the ranges): far out, an extended arm's
      // shoulder spends most of its 87 N m on gravity.
      const double ahead = q0[j] + 10 * 0.08 * v[j];
      const double lo = std::max(arm.range_lo(j), kReady[j] - 0.6), hi = std::min(arm.range_hi(j), kReady[j] + 0.6);
      if (ahead > hi || ahead < lo) v[j] *= -0.5;
    }
    jv.command(q0.data(), v, 0.08);
    for (int j = 0; j < kJoints; ++j) {
      const double expect = std::clamp(q0[j] + v[j] * 0.08, arm.range_lo(j), arm.range_hi(j));
      ASSERT_DOUBLE_EQ(jv.target()[j], expect);
    }
    step_controlled(m.get(), d.get(), 40, [&](int s) { jv.apply(m.get(), d.get(), s * 0.002); });
    const auto q1 = arm.positions(d.get());
    for (int j = 0; j < kArmJoints; ++j) worst = std::max(worst, std::fabs(q1[j] - jv.target()[j]));
  }
  EXPECT_LT(worst, 0.01) << "rad from the step's target";
  std::printf("joint-velocity control: worst end-of-step error %.4f rad over 50 random steps\n", worst);
}

// robosuite's delta input: +1 on x moves the goal 5 cm along the base's x from the current
// TCP; +1 about z turns it 0.5 rad; values beyond 1 are clipped.
TEST(OscControl, DeltaGoalSemantics) {
  const ModelPtr m = bare_model();
  DataPtr d = make_data(m.get());
  PandaArm arm(m.get());
  OscController osc(&arm);
  arm.set_positions(m.get(), d.get(), kReady);
  const Pose tcp = arm.tcp_pose(d.get());
  const double a[6] = {3, 0, -0.5, 0, 0, 1};
  osc.set_delta_goal(d.get(), a);
  EXPECT_NEAR(osc.goal().p[0] - tcp.p[0], 0.05, 1e-12);
  EXPECT_NEAR(osc.goal().p[2] - tcp.p[2], -0.025, 1e-12);
  EXPECT_NEAR(angle_between(osc.goal(), tcp), 0.5, 1e-9);
  const auto e = dense::orientation_error(osc.goal().R.data(), tcp.R.data());
  EXPECT_NEAR(e[2], 0.5, 1e-9);  // about the base's (here the world's) z
}

// The unloaded arm reaches commanded poses (up to 15 cm and 30 degrees away) through
// OSC_POSE delta actions at 20 Hz (25 substeps of 2 ms): each step the action is the
// remaining error in units of the scale, clipped, as a scripted policy would send it.
// Returns the most control steps any of 8 targets took to come within 1 mm and 1 degree
// (-1: one did not within 120 steps).
int steps_to_reach(const OscGains& gains) {
  const ModelPtr m = bare_model();
  DataPtr d = make_data(m.get());
  PandaArm arm(m.get());
  OscController osc(&arm, gains);
  Rng rng(5);
  int worst_steps = 0;
  for (int trial = 0; trial < 8; ++trial) {
    arm.set_positions(m.get(), d.get(), kReady);
    std::array<double, kArmJoints> rest{};
    for (int j = 0; j < kArmJoints; ++j) rest[j] = kReady[j];
    osc.set_rest_posture(rest);
    Pose target = arm.tcp_pose(d.get());
    for (int k = 0; k < 3; ++k) target.p[k] += rng.uniform(-0.15, 0.15) / std::sqrt(3.0);
    double axis[3] = {rng.normal(), rng.normal(), rng.normal()};
    const double norm = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    const double angle = rng.uniform(0.1, 0.52);
    for (double& x : axis) x *= angle / norm;
    target.R = dense::mul3(dense::rotation_from_axis_angle(axis).data(), target.R.data());
    int reached = -1;
    for (int step = 0; step <= 120 && reached < 0; ++step) {
      const Pose tcp = arm.tcp_pose(d.get());
      if (distance(tcp, target) < 1e-3 && angle_between(tcp, target) < 3.14159265 / 180) {
        reached = step;
        break;
      }
      const auto e = dense::orientation_error(target.R.data(), tcp.R.data());
      double a[6];
      for (int k = 0; k < 3; ++k) {
        a[k] = (target.p[k] - tcp.p[k]) / 0.05;
        a[3 + k] = e[k] / 0.5;
      }
      osc.set_delta_goal(d.get(), a);
      step_controlled(m.get(), d.get(), 25, [&](int) { osc.apply(m.get(), d.get()); });
      mj_forward(m.get(), d.get());
    }
    if (reached < 0) return -1;
    worst_steps = std::max(worst_steps, reached);
  }
  return worst_steps;
}

// robosuite's default (position and orientation decoupled) converges, slowly: the blocks'
// separate inertias leave a coupling between the TCP's rotation and its position. With the
// full Lambda the loop is the critically damped one of kp 150 (about 0.6 s).
TEST(OscControl, ReachesACommandedPose) {
  OscGains robosuite;
  const int decoupled = steps_to_reach(robosuite);
  OscGains full = robosuite;
  full.uncouple_pos_ori = false;
  const int coupled = steps_to_reach(full);
  std::printf("OSC, control steps (20 Hz) to 1 mm / 1 degree, worst of 8: decoupled %d, full Lambda %d\n",
              decoupled, coupled);
  ASSERT_GE(decoupled, 0);
  ASSERT_GE(coupled, 0);
  EXPECT_LE(decoupled, 80);
  EXPECT_LE(coupled, 15);
}
