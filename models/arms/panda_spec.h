// The Franka Emika Panda as Franka publishes it: the kinematic chain (modified
// Denavit-Hartenberg table), the joint position, velocity and torque limits, and the link
// inertias identified by Gaz et al. 2019 (as franka_ros records them). Every constant is
// cited in models/README.md "The Panda arm"; models/arms/panda.xml is written from these
// values and the tests check the compiled model against them.
#pragma once

#include <array>

namespace dia::models::panda {

constexpr int kArmJoints = 7;
constexpr int kFingers = 2;
constexpr int kJoints = kArmJoints + kFingers;  // the 9 joints D4RL's Kitchen observes

// One row of Craig's modified DH table: frame i is reached from frame i-1 by
// RotX(alpha) TransX(a) RotZ(theta_i) TransZ(d). Rows 0..6 are joints 1..7, row 7 the
// flange (theta = 0).
struct MdhRow {
  double a, d, alpha;
};
constexpr double kPi = 3.14159265358979323846;
constexpr std::array<MdhRow, kArmJoints + 1> kMdh = {{
    {0.0, 0.333, 0.0},
    {0.0, 0.0, -kPi / 2},
    {0.0, 0.316, kPi / 2},
    {0.0825, 0.0, kPi / 2},
    {-0.0825, 0.384, -kPi / 2},
    {0.0, 0.0, kPi / 2},
    {0.088, 0.0, kPi / 2},
    {0.0, 0.107, 0.0},  // flange
}};
// The Franka Hand on the flange: turned -45 degrees about the flange's z; the TCP (between
// the fingertips) 0.1034 m along it.
constexpr double kHandYaw = -kPi / 4;
constexpr double kTcpOffset = 0.1034;

// Joint limits (rad, rad/s, N m, rad/s^2).
constexpr std::array<double, kArmJoints> kQMin = {-2.8973, -1.7628, -2.8973, -3.0718,
                                                  -2.8973, -0.0175, -2.8973};
constexpr std::array<double, kArmJoints> kQMax = {2.8973, 1.7628, 2.8973, -0.0698,
                                                  2.8973, 3.7525, 2.8973};
constexpr std::array<double, kArmJoints> kDqMax = {2.1750, 2.1750, 2.1750, 2.1750,
                                                   2.6100, 2.6100, 2.6100};
constexpr std::array<double, kArmJoints> kTauMax = {87, 87, 87, 87, 12, 12, 12};
constexpr std::array<double, kArmJoints> kDdqMax = {15, 7.5, 10, 12.5, 15, 20, 20};  // rad/s^2
// The Franka Hand: each finger 0..0.04 m; 70 N continuous grasping force.
constexpr double kFingerMax = 0.04;
constexpr double kGraspForce = 70.0;

// Masses (kg) of links 1..7 (Gaz et al. 2019), the hand and one finger (franka_ros).
constexpr std::array<double, kArmJoints> kLinkMass = {4.970684, 0.646926, 3.228604, 3.587895,
                                                      1.225946, 1.666555, 0.735522};
constexpr double kHandMass = 0.73;
constexpr double kFingerMass = 0.015;

// Names in models/arms/panda.xml.
extern const char* const kJointNames[kJoints];  // panda_joint1..7, panda_finger_left, _right
extern const char* const kLinkNames[kArmJoints];  // panda_link1..7
constexpr const char* kTcpSite = "panda_tcp";
constexpr const char* kFlangeSite = "panda_flange";
constexpr const char* kHandBody = "panda_hand";
constexpr const char* kBaseBody = "panda_link0";

// A rigid transform: position and a row-major rotation matrix.
struct Pose {
  std::array<double, 3> p{};
  std::array<double, 9> R{{1, 0, 0, 0, 1, 0, 0, 0, 1}};
};
Pose compose(const Pose& a, const Pose& b);  // a * b

// Forward kinematics from the DH table, in the arm's base frame (link 0): frames 1..7
// (the joints), the flange and the TCP, in that order.
std::array<Pose, kArmJoints + 2> dh_forward(const std::array<double, kArmJoints>& q);

}  // namespace dia::models::panda
