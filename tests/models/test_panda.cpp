// The Panda model (models/arms/panda.xml) against Franka's published arm
// (models/arms/panda_spec.h, models/README.md "The Panda arm"): the kinematic chain equals
// the DH table's at random configurations, the limits and masses are the published ones,
// the joint ranges hold under saturating commands, and bias compensation holds a still pose.
#include <gtest/gtest.h>

#include <cmath>

#include "models/arms/joint_velocity_control.h"
#include "models/arms/panda_arm.h"
#include "models/arms/panda_spec.h"
#include "models/rng.h"

using namespace dia::models;
using namespace dia::models::panda;

namespace {

std::array<double, kArmJoints> random_q(Rng& rng, double margin = 0.0) {
  std::array<double, kArmJoints> q{};
  for (int j = 0; j < kArmJoints; ++j) q[j] = rng.uniform(kQMin[j] + margin, kQMax[j] - margin);
  return q;
}

std::array<double, kJoints> with_fingers(const std::array<double, kArmJoints>& q, double f) {
  std::array<double, kJoints> out{};
  for (int j = 0; j < kArmJoints; ++j) out[j] = q[j];
  out[7] = out[8] = f;
  return out;
}

double max_abs_diff(const double* a, const double* b, int n) {
  double m = 0;
  for (int i = 0; i < n; ++i) m = std::max(m, std::fabs(a[i] - b[i]));
  return m;
}

}  // namespace

TEST(Panda, ForwardKinematicsMatchesTheDhChain) {
  const ModelPtr m = bare_model();
  DataPtr d = make_data(m.get());
  PandaArm arm(m.get());
  Rng rng(2024);
  int bodies[kArmJoints];
  for (int i = 0; i < kArmJoints; ++i) bodies[i] = require_id(m.get(), mjOBJ_BODY, kLinkNames[i]);
  const int flange = require_id(m.get(), mjOBJ_SITE, kFlangeSite);
  double worst_p = 0, worst_R = 0;
  for (int trial = 0; trial < 100; ++trial) {
    const auto q = random_q(rng);
    arm.set_positions(m.get(), d.get(), with_fingers(q, 0.02));
    const auto dh = dh_forward(q);
    for (int i = 0; i < kArmJoints; ++i) {
      worst_p = std::max(worst_p, max_abs_diff(d->xpos + 3 * bodies[i], dh[i].p.data(), 3));
      worst_R = std::max(worst_R, max_abs_diff(d->xmat + 9 * bodies[i], dh[i].R.data(), 9));
    }
    worst_p = std::max(worst_p, max_abs_diff(d->site_xpos + 3 * flange, dh[7].p.data(), 3));
    const Pose tcp = arm.tcp_pose(d.get());
    worst_p = std::max(worst_p, max_abs_diff(tcp.p.data(), dh[8].p.data(), 3));
    worst_R = std::max(worst_R, max_abs_diff(tcp.R.data(), dh[8].R.data(), 9));
  }
  EXPECT_LT(worst_p, 1e-6) << "m";
  EXPECT_LT(worst_R, 1e-9);
  // The table itself: at zero angles the flange points down at (0.088, 0, 0.926), the
  // pose of Franka's kinematics figure (0.333 + 0.316 + 0.384 up, 0.107 back down).
  const auto zero = dh_forward({0, 0, 0, 0, 0, 0, 0});
  EXPECT_NEAR(zero[7].p[0], 0.088, 1e-12);
  EXPECT_NEAR(zero[7].p[2], 0.333 + 0.316 + 0.384 - 0.107, 1e-12);
}

TEST(Panda, LimitsAndMassesAreFrankas) {
  const ModelPtr m = bare_model();
  PandaArm arm(m.get());
  for (int j = 0; j < kArmJoints; ++j) {
    EXPECT_EQ(arm.range_lo(j), kQMin[j]) << j;
    EXPECT_EQ(arm.range_hi(j), kQMax[j]) << j;
    EXPECT_EQ(m->body_mass[require_id(m.get(), mjOBJ_BODY, kLinkNames[j])], kLinkMass[j]) << j;
  }
  for (int j = kArmJoints; j < kJoints; ++j) {
    EXPECT_EQ(arm.range_lo(j), 0.0);
    EXPECT_EQ(arm.range_hi(j), kFingerMax);
  }
  EXPECT_EQ(m->body_mass[arm.hand_body()], kHandMass);
  EXPECT_EQ(m->body_mass[require_id(m.get(), mjOBJ_BODY, "panda_finger_left")], kFingerMass);
  // Everything the arm moves: 7 links, the hand and the two fingers.
  const int link1 = require_id(m.get(), mjOBJ_BODY, kLinkNames[0]);
  double total = kHandMass + 2 * kFingerMass;
  for (double w : kLinkMass) total += w;
  EXPECT_NEAR(m->body_subtreemass[link1], total, 1e-9);
  EXPECT_THROW(PandaArm(compile_mjcf("empty", "<mujoco/>").get()), std::runtime_error);
}

// Saturating commands in both directions: velocity commands at Franka's velocity limits
// through the joint-velocity controller, then the largest torques Franka allows. Every
// joint reaches its range's end and stays within it (MuJoCo's limit constraint allows a
// small penetration under the full torque).
TEST(Panda, JointLimitsHoldUnderSaturatingCommands) {
  const ModelPtr m = bare_model();
  DataPtr d = make_data(m.get());
  PandaArm arm(m.get());
  JointVelocityController jv(&arm);
  for (double sign : {1.0, -1.0}) {
    arm.set_positions(m.get(), d.get(), with_fingers({0, 0, 0, -1.5, 0, 1.8, 0}, 0.02));
    double v[kJoints];
    for (int j = 0; j < kJoints; ++j) v[j] = sign * (j < kArmJoints ? 10.0 : 1.0);  // clipped
    double worst_over = 0;
    for (int step = 0; step < 60; ++step) {  // 60 x 80 ms: enough to cross every range
      const auto q0 = arm.positions(d.get());
      jv.command(q0.data(), v, 0.08);
      step_controlled(m.get(), d.get(), 40, [&](int s) { jv.apply(m.get(), d.get(), s * 0.002); });
      for (int j = 0; j < kJoints; ++j) {
        const double q = d->qpos[arm.qpos(j)];
        worst_over = std::max({worst_over, q - arm.range_hi(j), arm.range_lo(j) - q});
      }
    }
    mj_forward(m.get(), d.get());
    EXPECT_LT(worst_over, 0.01) << "sign " << sign;  // rad; measured 5e-3 (joint 3)
    for (int j = 0; j < kJoints; ++j) {
      const double end = sign > 0 ? arm.range_hi(j) : arm.range_lo(j);
      EXPECT_NEAR(d->qpos[arm.qpos(j)], end, 5e-3) << "joint " << j << " sign " << sign;
    }
    // The largest torques: bias compensation plus tau_max towards the limit.
    double worst_torque_over = 0;
    for (int s = 0; s < 1000; ++s) {
      mj_step1(m.get(), d.get());
      compensate_bias(arm, d.get());
      for (int j = 0; j < kArmJoints; ++j) d->qfrc_applied[arm.dof(j)] += sign * kTauMax[j];
      mj_step2(m.get(), d.get());
      for (int j = 0; j < kArmJoints; ++j) {
        const double q = d->qpos[arm.qpos(j)];
        worst_torque_over = std::max({worst_torque_over, q - arm.range_hi(j), arm.range_lo(j) - q});
      }
    }
    EXPECT_LT(worst_torque_over, 0.03) << "sign " << sign;
  }
}

// Bias compensation (gravity and Coriolis through MuJoCo's qfrc_bias) holds random still
// poses for a second; without it the same poses sag.
TEST(Panda, BiasCompensationHoldsAStillPose) {
  const ModelPtr m = bare_model();
  DataPtr d = make_data(m.get());
  PandaArm arm(m.get());
  Rng rng(7);
  double worst_held = 0, least_sag = 1e9;
  for (int trial = 0; trial < 20; ++trial) {
    const auto q = with_fingers(random_q(rng, 0.2), 0.03);  // the bare scene has nothing to touch
    for (bool compensate : {true, false}) {
      arm.set_positions(m.get(), d.get(), q);
      const Pose start = arm.tcp_pose(d.get());
      step_controlled(m.get(), d.get(), 500, [&](int) {
        if (compensate) {
          compensate_bias(arm, d.get());
        } else {
          for (int j = 0; j < kJoints; ++j) d->qfrc_applied[arm.dof(j)] = 0;
        }
      });
      mj_forward(m.get(), d.get());
      const Pose end = arm.tcp_pose(d.get());
      const double moved = max_abs_diff(start.p.data(), end.p.data(), 3);
      if (compensate) {
        worst_held = std::max(worst_held, max_abs_diff(q.data(), arm.positions(d.get()).data(), kJoints));
      } else {
        least_sag = std::min(least_sag, moved);
      }
    }
  }
  EXPECT_LT(worst_held, 1e-6) << "rad";
  EXPECT_GT(least_sag, 0.01) << "m: without compensation the arm falls";
}
