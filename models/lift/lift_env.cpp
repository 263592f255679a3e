#include "models/lift/lift_env.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "models/rng.h"
#include "models/state_io.h"

namespace dia::models::scenes {
extern const char* const kLiftSceneXml;
}

namespace dia::models {

namespace {
ModelPtr lift_model() {
  static const ModelPtr m = compile_mjcf("lift", scenes::kLiftSceneXml);
  return m;
}

// Pose servo of the floating base (an operational-space controller in miniature):
// critically damped, natural frequency 60 rad/s in translation and 40 rad/s in rotation,
// so a full 0.05 m command settles within about one control step. Explicit PD on 2 ms
// steps: w dt <= 0.12, well inside the stable range.
constexpr double kPosOmega = 60.0, kRotOmega = 40.0;
constexpr double kMaxForce = 60.0;   // N: the arm cannot press through the table
constexpr double kMaxTorque = 2.0;   // N m
}  // namespace

LiftEnv::LiftEnv(const EnvOptions& options)
    : shared_(lift_model()),
      model_(mj_copyModel(nullptr, shared_.get())),
      data_(make_data(model_)),
      max_steps_(options.max_episode_steps > 0 ? options.max_episode_steps
                                               : lift::kMaxEpisodeSteps) {
  const mjModel* m = model_;
  cube_body_ = require_id(m, mjOBJ_BODY, "cube");
  cube_geom_ = require_id(m, mjOBJ_GEOM, "cube");
  gripper_body_ = require_id(m, mjOBJ_BODY, "gripper");
  finger_l_body_ = require_id(m, mjOBJ_BODY, "finger_l");
  finger_r_body_ = require_id(m, mjOBJ_BODY, "finger_r");
  cube_qpos_ = m->jnt_qposadr[require_id(m, mjOBJ_JOINT, "cube_joint")];
  const int gj = require_id(m, mjOBJ_JOINT, "gripper_joint");
  gripper_qpos_ = m->jnt_qposadr[gj];
  gripper_dof_ = m->jnt_dofadr[gj];
  finger_l_qpos_ = m->jnt_qposadr[require_id(m, mjOBJ_JOINT, "finger_l")];
  finger_r_qpos_ = m->jnt_qposadr[require_id(m, mjOBJ_JOINT, "finger_r")];
}

LiftEnv::~LiftEnv() {
  data_.reset();
  mj_deleteModel(model_);
}

double LiftEnv::cube_z() const { return data_->xpos[3 * cube_body_ + 2]; }

std::vector<float> LiftEnv::reset(uint64_t seed) {
  Rng rng(seed);
  // Cube: half-size U[0.020, 0.022], density 1000, centre within +-0.03 of the table
  // centre, any rotation about z (robosuite's Lift placement).
  half_size_ = rng.uniform(0.020, 0.022);
  const double h = half_size_;
  for (int k = 0; k < 3; ++k) model_->geom_size[3 * cube_geom_ + k] = h;
  model_->geom_rbound[cube_geom_] = std::sqrt(3.0) * h;
  const double mass = 1000.0 * 8 * h * h * h;
  model_->body_mass[cube_body_] = mass;
  for (int k = 0; k < 3; ++k) model_->body_inertia[3 * cube_body_ + k] = mass * 4 * h * h / 6;
  const double cx = rng.uniform(-0.03, 0.03), cy = rng.uniform(-0.03, 0.03);
  const double yaw = rng.uniform(0.0, 6.283185307179586);
  // Gripper: above the table, fingers open, pointing down, a little start noise.
  const double gx = -0.1 + rng.uniform(-0.01, 0.01), gy = rng.uniform(-0.01, 0.01),
               gz = 1.0 + rng.uniform(-0.01, 0.01);

  mj_resetData(model_, data_.get());
  mjtNum* q = data_->qpos;
  q[cube_qpos_ + 0] = cx;
  q[cube_qpos_ + 1] = cy;
  q[cube_qpos_ + 2] = lift::kTableTop + h;
  q[cube_qpos_ + 3] = std::cos(yaw / 2);
  q[cube_qpos_ + 4] = 0;
  q[cube_qpos_ + 5] = 0;
  q[cube_qpos_ + 6] = std::sin(yaw / 2);
  q[gripper_qpos_ + 0] = gx;
  q[gripper_qpos_ + 1] = gy;
  q[gripper_qpos_ + 2] = gz;
  q[gripper_qpos_ + 3] = 1;
  q[gripper_qpos_ + 4] = q[gripper_qpos_ + 5] = q[gripper_qpos_ + 6] = 0;
  q[finger_l_qpos_] = q[finger_r_qpos_] = lift::kFingerOpen;
  data_->ctrl[0] = data_->ctrl[1] = lift::kFingerOpen;
  target_pos_ = {gx, gy, gz};
  target_quat_ = {1, 0, 0, 0};
  mj_forward(model_, data_.get());
  elapsed_ = 0;
  started_ = true;
  done_ = false;
  return observation();
}

void LiftEnv::set_cube_pose(double x, double y, double z, double yaw) {
  if (!started_) throw std::logic_error("lift: set_cube_pose() before reset()");
  mjtNum* q = data_->qpos + cube_qpos_;
  q[0] = x;
  q[1] = y;
  q[2] = z;
  q[3] = std::cos(yaw / 2);
  q[4] = q[5] = 0;
  q[6] = std::sin(yaw / 2);
  const int dof = model_->jnt_dofadr[model_->body_jntadr[cube_body_]];
  for (int k = 0; k < 6; ++k) data_->qvel[dof + k] = 0;
  mj_forward(model_, data_.get());
}

std::vector<float> LiftEnv::observation() const {
  const mjData* d = data_.get();
  std::vector<float> o(lift::kObsDim);
  const mjtNum* ep = d->xpos + 3 * gripper_body_;
  const mjtNum* eq = d->xquat + 4 * gripper_body_;
  const mjtNum* cp = d->xpos + 3 * cube_body_;
  const mjtNum* cq = d->xquat + 4 * cube_body_;
  // Quaternions in robosuite's order (x, y, z, w).
  for (int k = 0; k < 3; ++k) o[lift::kEefPos + k] = static_cast<float>(ep[k]);
  for (int k = 0; k < 3; ++k) o[lift::kEefQuat + k] = static_cast<float>(eq[k + 1]);
  o[lift::kEefQuat + 3] = static_cast<float>(eq[0]);
  // Finger joints as the Panda reports them: left +, right - (opening is +-0.04).
  o[lift::kGripperQpos + 0] = static_cast<float>(d->qpos[finger_l_qpos_]);
  o[lift::kGripperQpos + 1] = static_cast<float>(-d->qpos[finger_r_qpos_]);
  for (int k = 0; k < 3; ++k) o[lift::kCubePos + k] = static_cast<float>(cp[k]);
  for (int k = 0; k < 3; ++k) o[lift::kCubeQuat + k] = static_cast<float>(cq[k + 1]);
  o[lift::kCubeQuat + 3] = static_cast<float>(cq[0]);
  // robosuite's gripper_to_cube_pos: eef position minus cube position.
  for (int k = 0; k < 3; ++k) o[lift::kGripperToCube + k] = static_cast<float>(ep[k] - cp[k]);
  return o;
}

void LiftEnv::apply_servo_forces() {
  mjData* d = data_.get();
  const mjModel* m = model_;
  std::fill(d->xfrc_applied, d->xfrc_applied + 6 * m->nbody, 0.0);
  const double g = -m->opt.gravity[2];
  // Gravity compensation of the hand (each body's own weight at its COM, which the scene
  // puts at the body origin): the servo then needs no integral term and holds still on a
  // zero action.
  for (int b : {gripper_body_, finger_l_body_, finger_r_body_}) {
    d->xfrc_applied[6 * b + 2] += m->body_mass[b] * g;
  }
  const double mass = m->body_subtreemass[gripper_body_];
  const mjtNum* p = d->qpos + gripper_qpos_;
  const mjtNum* v = d->qvel + gripper_dof_;  // linear (world frame), then angular (local)
  double f[3], fn = 0;
  for (int k = 0; k < 3; ++k) {
    f[k] = mass * (kPosOmega * kPosOmega * (target_pos_[k] - p[k]) - 2 * kPosOmega * v[k]);
    fn += f[k] * f[k];
  }
  fn = std::sqrt(fn);
  const double fs = fn > kMaxForce ? kMaxForce / fn : 1.0;
  mjtNum err_local[3], quat[4] = {p[3], p[4], p[5], p[6]}, tgt[4];
  std::copy(target_quat_.begin(), target_quat_.end(), tgt);
  mju_subQuat(err_local, tgt, quat);  // rotation from current to target, local frame
  const double inertia = m->body_inertia[3 * gripper_body_];
  mjtNum tau_local[3], tau_world[3];
  double tn = 0;
  for (int k = 0; k < 3; ++k) {
    tau_local[k] = inertia * (kRotOmega * kRotOmega * err_local[k] - 2 * kRotOmega * v[3 + k]);
    tn += tau_local[k] * tau_local[k];
  }
  tn = std::sqrt(tn);
  const double ts = tn > kMaxTorque ? kMaxTorque / tn : 1.0;
  mju_rotVecQuat(tau_world, tau_local, quat);
  for (int k = 0; k < 3; ++k) {
    d->xfrc_applied[6 * gripper_body_ + k] += f[k] * fs;
    d->xfrc_applied[6 * gripper_body_ + 3 + k] += tau_world[k] * ts;
  }
}

StepResult LiftEnv::step(const float* action, std::size_t action_size) {
  if (!started_) throw std::logic_error("lift: step() before reset()");
  if (done_) throw std::logic_error("lift: step() after the episode ended; call reset()");
  if (action_size != static_cast<std::size_t>(lift::kActionDim) || action == nullptr) {
    throw std::invalid_argument("lift: action must have 7 values, got " +
                                std::to_string(action_size));
  }
  for (int k = 0; k < lift::kActionDim; ++k) {
    if (!std::isfinite(action[k])) {
      throw std::invalid_argument("lift: non-finite action value at dim " + std::to_string(k));
    }
  }
  auto clip = [](float a) { return std::clamp(static_cast<double>(a), -1.0, 1.0); };
  mjData* d = data_.get();
  // Delta pose targets: the target moves by the scaled action and stays where it is on a
  // zero action, so +1 for one step ends 0.05 m further once the servo settles. It is kept
  // within one full step (0.05 m, 0.5 rad) of the actual pose, so a hand blocked by the
  // table or the cube cannot wind its target up (robosuite's OSC re-bases the goal on the
  // current pose every step for the same reason).
  const mjtNum* p = d->qpos + gripper_qpos_;
  double off[3], off_n = 0;
  for (int k = 0; k < 3; ++k) {
    off[k] = target_pos_[k] + lift::kPosScale * clip(action[k]) - p[k];
    off_n += off[k] * off[k];
  }
  off_n = std::sqrt(off_n);
  const double off_s = off_n > lift::kPosScale ? lift::kPosScale / off_n : 1.0;
  for (int k = 0; k < 3; ++k) target_pos_[k] = p[k] + off[k] * off_s;
  // Rotation: a world-frame axis-angle applied to the target orientation.
  mjtNum rotvec[3] = {lift::kRotScale * clip(action[3]), lift::kRotScale * clip(action[4]),
                      lift::kRotScale * clip(action[5])};
  const double angle = mju_norm3(rotvec);
  mjtNum dq[4] = {1, 0, 0, 0};
  if (angle > 1e-12) {
    mjtNum axis[3] = {rotvec[0] / angle, rotvec[1] / angle, rotvec[2] / angle};
    mju_axisAngle2Quat(dq, axis, angle);
  }
  mjtNum cur[4] = {p[3], p[4], p[5], p[6]}, prev[4], tgt[4];
  std::copy(target_quat_.begin(), target_quat_.end(), prev);
  mju_mulQuat(tgt, dq, prev);
  mju_normalize4(tgt);
  mjtNum lead[3];
  mju_subQuat(lead, tgt, cur);  // local frame, |lead| = angle from current to target
  const double lead_n = mju_norm3(lead);
  if (lead_n > lift::kRotScale) {
    for (int k = 0; k < 3; ++k) lead[k] *= lift::kRotScale / lead_n;
    mju_copy4(tgt, cur);
    mju_quatIntegrate(tgt, lead, 1.0);  // cur rotated by the clamped local rotation
  }
  std::copy(tgt, tgt + 4, target_quat_.begin());
  // Gripper: -1 open, +1 closed (robomimic), continuous in between.
  const double grip = lift::kFingerOpen * (1.0 - clip(action[6])) / 2.0;
  d->ctrl[0] = d->ctrl[1] = grip;
  for (int s = 0; s < lift::kSubsteps; ++s) {
    apply_servo_forces();
    mj_step(model_, d);
  }
  mj_forward(model_, d);
  check_sim_warnings("lift", d);
  ++elapsed_;
  StepResult r;
  r.obs = observation();
  r.info.success = success_now();
  r.reward = r.info.success ? 1.0 : 0.0;
  r.info.eef_x = r.obs[0];
  r.info.eef_y = r.obs[1];
  r.info.elapsed_steps = elapsed_;
  r.terminated = false;  // robomimic fine-tuning runs the full 300 steps
  r.truncated = elapsed_ >= max_steps_;
  done_ = r.truncated;
  return r;
}

std::vector<uint8_t> LiftEnv::save_state() const {
  state::Writer w(state::kEnvMagic, name_);
  w.episode_header(max_steps_, started_, done_);
  w.i64(elapsed_);
  // The per-episode cube, as reset() wrote it into this env's model copy.
  w.f64(half_size_);
  w.f64s(model_->geom_size + 3 * cube_geom_, 3);
  w.f64(model_->geom_rbound[cube_geom_]);
  w.f64(model_->body_mass[cube_body_]);
  w.f64s(model_->body_inertia + 3 * cube_body_, 3);
  state::write_mj_state(w, model_, data_.get());
  w.f64s(target_pos_.data(), target_pos_.size());
  w.f64s(target_quat_.data(), target_quat_.size());
  return w.finish();
}

void LiftEnv::restore_state(const uint8_t* data, std::size_t size) {
  state::Reader r(data, size, state::kEnvMagic, name_, "lift: restore_state");
  const auto [started, done] = r.episode_header(max_steps_);
  const int64_t elapsed = r.i64();
  if (elapsed < 0 || elapsed > max_steps_) r.fail("bad elapsed step count " + std::to_string(elapsed));
  auto positive = [&](double v, const char* what) {
    if (!(std::isfinite(v) && v > 0)) r.fail(std::string(what) + " must be finite and positive");
    return v;
  };
  const double half = positive(r.f64(), "cube half size");
  const auto gsize = r.f64s(3, "cube geom_size");
  const double rbound = positive(r.f64(), "cube geom_rbound");
  const double mass = positive(r.f64(), "cube mass");
  const auto inertia = r.f64s(3, "cube inertia");
  for (double v : gsize) positive(v, "cube geom_size");
  for (double v : inertia) positive(v, "cube inertia");
  const state::MjState mj = state::read_mj_state(r, model_);
  const auto tpos = r.f64s(3, "target position");
  const auto tquat = r.f64s(4, "target quaternion");
  r.expect_end();
  // Validated: apply, the model first (mj_forward in apply_mj_state reads it).
  half_size_ = half;
  std::copy(gsize.begin(), gsize.end(), model_->geom_size + 3 * cube_geom_);
  model_->geom_rbound[cube_geom_] = rbound;
  model_->body_mass[cube_body_] = mass;
  std::copy(inertia.begin(), inertia.end(), model_->body_inertia + 3 * cube_body_);
  state::apply_mj_state(mj, model_, data_.get());
  std::copy(tpos.begin(), tpos.end(), target_pos_.begin());
  std::copy(tquat.begin(), tquat.end(), target_quat_.begin());
  elapsed_ = static_cast<int>(elapsed);
  started_ = started;
  done_ = done;
}

}  // namespace dia::models
