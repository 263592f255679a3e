#include "models/arms/panda_spec.h"

#include <cmath>

namespace dia::models::panda {

const char* const kJointNames[kJoints] = {"panda_joint1",      "panda_joint2",      "panda_joint3",
                                          "panda_joint4",      "panda_joint5",      "panda_joint6",
                                          "panda_joint7",      "panda_finger_left", "panda_finger_right"};
const char* const kLinkNames[kArmJoints] = {"panda_link1", "panda_link2", "panda_link3", "panda_link4",
                                            "panda_link5", "panda_link6", "panda_link7"};

Pose compose(const Pose& a, const Pose& b) {
  Pose c;
  for (int i = 0; i < 3; ++i) {
    c.p[i] = a.p[i];
    for (int k = 0; k < 3; ++k) c.p[i] += a.R[3 * i + k] * b.p[k];
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += a.R[3 * i + k] * b.R[3 * k + j];
      c.R[3 * i + j] = s;
    }
  }
  return c;
}

namespace {

Pose rot_x(double t) {
  Pose p;
  const double c = std::cos(t), s = std::sin(t);
  p.R = {1, 0, 0, 0, c, -s, 0, s, c};
  return p;
}

Pose rot_z(double t) {
  Pose p;
  const double c = std::cos(t), s = std::sin(t);
  p.R = {c, -s, 0, s, c, 0, 0, 0, 1};
  return p;
}

Pose translate(double x, double y, double z) {
  Pose p;
  p.p = {x, y, z};
  return p;
}

// Craig's convention: RotX(alpha) TransX(a) RotZ(theta) TransZ(d).
Pose mdh(const MdhRow& r, double theta) {
  return compose(compose(compose(rot_x(r.alpha), translate(r.a, 0, 0)), rot_z(theta)),
                 translate(0, 0, r.d));
}

}  // namespace

std::array<Pose, kArmJoints + 2> dh_forward(const std::array<double, kArmJoints>& q) {
  std::array<Pose, kArmJoints + 2> out;
  Pose T;
  for (int i = 0; i < kArmJoints; ++i) {
    T = compose(T, mdh(kMdh[static_cast<std::size_t>(i)], q[static_cast<std::size_t>(i)]));
    out[static_cast<std::size_t>(i)] = T;
  }
  T = compose(T, mdh(kMdh[kArmJoints], 0.0));
  out[kArmJoints] = T;
  out[kArmJoints + 1] = compose(compose(T, rot_z(kHandYaw)), translate(0, 0, kTcpOffset));
  return out;
}

}  // namespace dia::models::panda
