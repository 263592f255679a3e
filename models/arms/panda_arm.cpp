#include "models/arms/panda_arm.h"

#include <stdexcept>
#include <string>

namespace dia::models::scenes {
extern const char* const kPandaXml;
extern const char* const kPandaBareSceneXml;
}  // namespace dia::models::scenes

namespace dia::models::panda {

const char* panda_xml() { return scenes::kPandaXml; }

ModelPtr bare_model() {
  static const ModelPtr m =
      compile_mjcf("panda_bare", scenes::kPandaBareSceneXml, {{"panda.xml", scenes::kPandaXml}});
  return m;
}

PandaArm::PandaArm(const mjModel* m)
    : jacp_(3 * static_cast<std::size_t>(m->nv)), jacr_(3 * static_cast<std::size_t>(m->nv)) {
  for (int j = 0; j < kJoints; ++j) {
    const int id = require_id(m, mjOBJ_JOINT, kJointNames[j]);
    const int type = m->jnt_type[id];
    if (type != (j < kArmJoints ? mjJNT_HINGE : mjJNT_SLIDE) || !m->jnt_limited[id])
      throw std::runtime_error(std::string("panda: joint ") + kJointNames[j] +
                               " is not a limited hinge (arm) / slide (finger)");
    qpos_[static_cast<std::size_t>(j)] = m->jnt_qposadr[id];
    dof_[static_cast<std::size_t>(j)] = m->jnt_dofadr[id];
    lo_[static_cast<std::size_t>(j)] = m->jnt_range[2 * id];
    hi_[static_cast<std::size_t>(j)] = m->jnt_range[2 * id + 1];
  }
  // The arm's dofs form one chain, joint 1 first: arm_mass_matrix walks it.
  for (int j = 1; j < kArmJoints; ++j)
    if (m->dof_parentid[dof(j)] != dof(j - 1))
      throw std::runtime_error("panda: the arm joints are not one chain in order");
  if (m->dof_parentid[dof(0)] != -1)
    throw std::runtime_error("panda: the arm's base must be welded to the world");
  tcp_site_ = require_id(m, mjOBJ_SITE, kTcpSite);
  base_body_ = require_id(m, mjOBJ_BODY, kBaseBody);
  hand_body_ = require_id(m, mjOBJ_BODY, kHandBody);
}

std::array<double, kJoints> PandaArm::positions(const mjData* d) const {
  std::array<double, kJoints> q{};
  for (int j = 0; j < kJoints; ++j) q[static_cast<std::size_t>(j)] = d->qpos[qpos(j)];
  return q;
}

std::array<double, kJoints> PandaArm::velocities(const mjData* d) const {
  std::array<double, kJoints> v{};
  for (int j = 0; j < kJoints; ++j) v[static_cast<std::size_t>(j)] = d->qvel[dof(j)];
  return v;
}

void PandaArm::set_positions(const mjModel* m, mjData* d, const std::array<double, kJoints>& q) const {
  for (int j = 0; j < kJoints; ++j) {
    d->qpos[qpos(j)] = q[static_cast<std::size_t>(j)];
    d->qvel[dof(j)] = 0;
  }
  mj_forward(m, d);
}

Pose PandaArm::tcp_pose(const mjData* d) const {
  Pose p;
  for (int k = 0; k < 3; ++k) p.p[static_cast<std::size_t>(k)] = d->site_xpos[3 * tcp_site_ + k];
  for (int k = 0; k < 9; ++k) p.R[static_cast<std::size_t>(k)] = d->site_xmat[9 * tcp_site_ + k];
  return p;
}

Pose PandaArm::base_pose(const mjData* d) const {
  Pose p;
  for (int k = 0; k < 3; ++k) p.p[static_cast<std::size_t>(k)] = d->xpos[3 * base_body_ + k];
  for (int k = 0; k < 9; ++k) p.R[static_cast<std::size_t>(k)] = d->xmat[9 * base_body_ + k];
  return p;
}

void PandaArm::tcp_jacobian(const mjModel* m, const mjData* d, double* J) {
  mj_jacSite(m, d, jacp_.data(), jacr_.data(), tcp_site_);
  const int nv = m->nv;
  for (int r = 0; r < 3; ++r)
    for (int j = 0; j < kArmJoints; ++j) {
      J[r * kArmJoints + j] = jacp_[static_cast<std::size_t>(r * nv + dof(j))];
      J[(r + 3) * kArmJoints + j] = jacr_[static_cast<std::size_t>(r * nv + dof(j))];
    }
}

void PandaArm::arm_mass_matrix(const mjModel* m, const mjData* d, double* M) const {
  // MuJoCo's sparse qM holds, for dof i, the diagonal at dof_Madr[i] followed by the
  // entries of its ancestors (dof_parentid chain) in order; the arm's ancestors are arm
  // dofs only (checked in the constructor).
  for (int i = 0; i < kArmJoints; ++i) {
    int adr = m->dof_Madr[dof(i)];
    M[i * kArmJoints + i] = d->qM[adr];
    for (int j = i - 1; j >= 0; --j) {
      M[i * kArmJoints + j] = M[j * kArmJoints + i] = d->qM[++adr];
    }
  }
}

void compensate_bias(const PandaArm& arm, mjData* d) {
  for (int j = 0; j < kJoints; ++j) d->qfrc_applied[arm.dof(j)] = d->qfrc_bias[arm.dof(j)];
}

}  // namespace dia::models::panda
