#include "models/kitchen/kitchen_env.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "models/state_io.h"

namespace dia::models::scenes {
extern const char* const kKitchenSceneXml;
}

namespace dia::models {

namespace kitchen {

const std::array<std::string, kNumElements>& element_names() {
  static const std::array<std::string, kNumElements> n = {
      "bottom burner", "top burner", "light switch", "slide cabinet", "microwave", "kettle"};
  return n;
}

const std::array<std::string, kNumElements>& element_labels() {
  static const std::array<std::string, kNumElements> n = {"bburner", "tburner",   "light",
                                                          "slide",   "microwave", "kettle"};
  return n;
}

const std::array<double, kObjectDim>& goal_values() {
  // bottom knob, top knob, light switch, slide cabinet, microwave, kettle (x y z, w x y z).
  static const std::array<double, kObjectDim> g = {-0.9, -0.9, -0.7, 0.45, -1.0, -0.2,
                                                   0.45, 0.85, 1.0,  0.0,  0.0,  0.0};
  return g;
}

std::array<int, 4> targets_of(const std::string& task) {
  if (task == "kitchen") return {kMicrowave, kKettle, kLightSwitch, kSlideCabinet};
  if (task == "kitchen_mixed") return {kMicrowave, kKettle, kBottomBurner, kLightSwitch};
  throw std::invalid_argument("unknown kitchen task '" + task + "' (kitchen or kitchen_mixed)");
}

double distance_to_goal(int e, const double* objects) {
  const auto& g = goal_values();
  double s = 0;
  for (int k = 0; k < kSliceSize[e]; ++k) {
    const double d = objects[kSliceOffset[e] + k] - g[kSliceOffset[e] + k];
    s += d * d;
  }
  return std::sqrt(s);
}

}  // namespace kitchen

namespace {

using namespace kitchen;

ModelPtr kitchen_model() {
  static const ModelPtr m = compile_mjcf("kitchen", scenes::kKitchenSceneXml);
  return m;
}

// Workspace of the eef (world frame): the servo targets are clamped to it, so the
// fingertips stay above the counter top (z 0.8) and the hand within reach of every element.
constexpr double kLo[3] = {-0.8, -0.2, 0.81}, kHi[3] = {1.0, 0.6, 1.4};

// Counter-based uniform noise in [-1, 1): a function of (seed, step, value index) only, so
// the observation needs no RNG state and observation() recomputes exactly what step()
// returned.
double noise_unit(uint64_t seed, int step, int index) {
  uint64_t x = derive_seed(seed, static_cast<uint64_t>(step), static_cast<uint64_t>(index));
  return static_cast<double>(x >> 11) * 0x1.0p-52 - 1.0;
}

const char* const kElementJoint[kNumElements] = {"bottom_knob",   "top_knob",  "light_switch",
                                                 "slide_cabinet", "microwave", "kettle"};

}  // namespace

KitchenEnv::KitchenEnv(const std::string& task, const EnvOptions& options)
    : name_(task),
      model_(kitchen_model()),
      data_(make_data(model_.get())),
      max_steps_(options.max_episode_steps > 0 ? options.max_episode_steps : kMaxEpisodeSteps),
      targets_(targets_of(task)) {
  const mjModel* m = model_.get();
  pre_qpos_.resize(static_cast<std::size_t>(m->nq));
  pre_qvel_.resize(static_cast<std::size_t>(m->nv));
  pre_act_.resize(static_cast<std::size_t>(m->na));
  pre_ctrl_.resize(static_cast<std::size_t>(m->nu));
  gripper_body_ = require_id(m, mjOBJ_BODY, "gripper");
  const int gx = require_id(m, mjOBJ_JOINT, "gripper_x");
  gripper_qpos_ = m->jnt_qposadr[gx];
  gripper_dof_ = m->jnt_dofadr[gx];
  // The three slides are consecutive (x, y, z); the scene guarantees it, check anyway.
  if (m->jnt_qposadr[require_id(m, mjOBJ_JOINT, "gripper_z")] != gripper_qpos_ + 2)
    throw std::runtime_error("kitchen: the gripper slides must be consecutive x, y, z");
  finger_l_qpos_ = m->jnt_qposadr[require_id(m, mjOBJ_JOINT, "finger_l")];
  finger_r_qpos_ = m->jnt_qposadr[require_id(m, mjOBJ_JOINT, "finger_r")];
  for (int e = 0; e < kNumElements; ++e) {
    const int j = require_id(m, mjOBJ_JOINT, kElementJoint[e]);
    elem_qpos_[e] = m->jnt_qposadr[j];
    elem_dof_[e] = m->jnt_dofadr[j];
  }
  for (int k = 0; k < 3; ++k) gripper_origin_[k] = m->body_pos[3 * gripper_body_ + k];
}

bool KitchenEnv::is_target(int e) const {
  return std::find(targets_.begin(), targets_.end(), e) != targets_.end();
}

int KitchenEnv::targets_completed() const {
  int n = 0;
  for (int e : targets_) n += completed(e) ? 1 : 0;
  return n;
}

std::array<double, kObjectDim> KitchenEnv::objects() const {
  std::array<double, kObjectDim> o{};
  for (int e = 0; e < kNumElements; ++e)
    for (int k = 0; k < kSliceSize[e]; ++k) o[kSliceOffset[e] + k] = data_->qpos[elem_qpos_[e] + k];
  return o;
}

std::array<double, 3> KitchenEnv::eef() const {
  const mjtNum* p = data_->xpos + 3 * gripper_body_;
  return {p[0], p[1], p[2]};
}

std::vector<float> KitchenEnv::reset(uint64_t seed) {
  mjData* d = data_.get();
  const mjModel* m = model_.get();
  // D4RL's reset: one fixed simulator state (the scene's initial configuration), fingers
  // open; episodes differ only by the observation noise.
  mj_resetData(m, d);
  d->qpos[finger_l_qpos_] = d->qpos[finger_r_qpos_] = kFingerOpen;
  for (int k = 0; k < 3; ++k) d->ctrl[k] = 0;  // servo targets = the start pose
  d->ctrl[3] = d->ctrl[4] = kFingerOpen;
  // The hand's weight, cancelled on the z slide (MuJoCo 2.2 has no gravcomp).
  d->qfrc_applied[gripper_dof_ + 2] = m->body_subtreemass[gripper_body_] * -m->opt.gravity[2];
  mj_forward(m, d);
  noise_seed_ = seed;
  elapsed_ = 0;
  completed_mask_ = 0;
  order_.clear();
  started_ = true;
  done_ = false;
  return observation();
}

std::vector<float> KitchenEnv::observation() const {
  const mjData* d = data_.get();
  std::vector<float> o(kObsDim);
  const auto e = eef();
  double v[kRobotDim + kObjectDim];
  for (int k = 0; k < 3; ++k) v[kEefPos + k] = e[k];
  v[kFingerQpos + 0] = d->qpos[finger_l_qpos_];
  v[kFingerQpos + 1] = -d->qpos[finger_r_qpos_];
  const auto obj = objects();
  for (int k = 0; k < kObjectDim; ++k) v[kObjects + k] = obj[k];
  for (int k = 0; k < kRobotDim + kObjectDim; ++k)
    o[k] = static_cast<float>(v[k] + kObsNoise * noise_unit(noise_seed_, elapsed_, k));
  // The goal block (D4RL: the goal over the state, zero for non-target elements), no noise.
  const auto& g = goal_values();
  for (int el : targets_)
    for (int k = 0; k < kSliceSize[el]; ++k)
      o[kGoal + kSliceOffset[el] + k] = static_cast<float>(g[kSliceOffset[el] + k]);
  return o;
}

void KitchenEnv::set_element(int e, const std::vector<double>& values) {
  if (!started_) throw std::logic_error("kitchen: set_element() before reset()");
  if (e < 0 || e >= kNumElements || static_cast<int>(values.size()) != kSliceSize[e])
    throw std::invalid_argument("kitchen: set_element: bad element or value count");
  mjData* d = data_.get();
  for (int k = 0; k < kSliceSize[e]; ++k) d->qpos[elem_qpos_[e] + k] = values[k];
  const int nv = e == kKettle ? 6 : 1;
  for (int k = 0; k < nv; ++k) d->qvel[elem_dof_[e] + k] = 0;
  mj_forward(model_.get(), d);
}

void KitchenEnv::update_completion(int* newly_completed_targets) {
  const auto obj = objects();
  *newly_completed_targets = 0;
  for (int e = 0; e < kNumElements; ++e) {
    if (completed(e) || distance_to_goal(e, obj.data()) >= kThreshold) continue;
    // D4RL removes a completed task from the ones still to complete: it counts once,
    // even if the element is moved away from its goal later.
    completed_mask_ |= 1u << e;
    order_.push_back(e);
    if (is_target(e)) ++*newly_completed_targets;
  }
}

StepResult KitchenEnv::step(const float* action, std::size_t action_size) {
  if (!started_) throw std::logic_error(name_ + ": step() before reset()");
  if (done_) throw std::logic_error(name_ + ": step() after the episode ended; call reset()");
  if (action_size != static_cast<std::size_t>(kActionDim) || action == nullptr)
    throw std::invalid_argument(name_ + ": action must have 4 values, got " +
                                std::to_string(action_size));
  for (int k = 0; k < kActionDim; ++k)
    if (!std::isfinite(action[k]))
      throw std::invalid_argument(name_ + ": non-finite action value at dim " + std::to_string(k));
  auto clip = [](float a) { return std::clamp(static_cast<double>(a), -1.0, 1.0); };
  mjData* d = data_.get();
  const mjModel* m = model_.get();
  // Delta position targets as in Lift: the servo target moves by the scaled action, holds on
  // a zero action, and stays within one full step of the actual position (a hand blocked by
  // a stop or a handle does not wind its target up), inside the workspace.
  for (int k = 0; k < 3; ++k) {
    const double q = d->qpos[gripper_qpos_ + k];
    double t = d->ctrl[k] + kPosScale * clip(action[k]);
    t = std::clamp(t, q - kPosScale, q + kPosScale);
    t = std::clamp(t, kLo[k] - gripper_origin_[k], kHi[k] - gripper_origin_[k]);
    d->ctrl[k] = t;
  }
  d->ctrl[3] = d->ctrl[4] = kFingerOpen * (1.0 - clip(action[3])) / 2.0;
  const double pre_time = d->time;
  std::copy(d->qpos, d->qpos + m->nq, pre_qpos_.begin());
  std::copy(d->qvel, d->qvel + m->nv, pre_qvel_.begin());
  std::copy(d->act, d->act + m->na, pre_act_.begin());
  std::copy(d->ctrl, d->ctrl + m->nu, pre_ctrl_.begin());
  for (int s = 0; s < kSubsteps; ++s) mj_step(m, d);
  mj_forward(m, d);
  ++elapsed_;
  // A diverged step (MuJoCo has already reset the data to the model's defaults) puts back the
  // state from before the step (finite, this episode's), clears the warnings and ends the
  // episode with reward 0; the rest of the result is built as for any step.
  const bool diverged = sim_diverged(d);
  int newly = 0;
  if (diverged) {
    std::copy(pre_qpos_.begin(), pre_qpos_.end(), d->qpos);
    std::copy(pre_qvel_.begin(), pre_qvel_.end(), d->qvel);
    std::copy(pre_act_.begin(), pre_act_.end(), d->act);
    std::copy(pre_ctrl_.begin(), pre_ctrl_.end(), d->ctrl);
    d->time = pre_time;
    for (auto& w : d->warning) w.number = w.lastinfo = 0;
    mj_forward(m, d);
  } else {
    update_completion(&newly);
  }
  StepResult r;
  r.obs = observation();
  r.reward = newly;
  r.info.diverged = diverged;
  r.info.success = targets_completed() == 4;  // a diverged step completes nothing
  const auto e = eef();
  r.info.eef_x = static_cast<float>(e[0]);
  r.info.eef_y = static_cast<float>(e[1]);
  r.info.elapsed_steps = elapsed_;
  r.info.completed = static_cast<uint32_t>(completed_mask_);
  r.terminated = diverged || r.info.success;  // D4RL: TERMINATE_ON_TASK_COMPLETE
  r.truncated = !r.terminated && elapsed_ >= max_steps_;
  done_ = r.terminated || r.truncated;
  return r;
}

std::vector<uint8_t> KitchenEnv::save_state() const {
  state::Writer w(state::kEnvMagic, name_);
  w.episode_header(max_steps_, started_, done_);
  w.i64(elapsed_);
  w.u64(noise_seed_);
  w.u64(completed_mask_);
  w.u64(order_.size());
  for (int e : order_) w.u64(static_cast<uint64_t>(e));
  state::write_mj_state(w, model_.get(), data_.get());
  return w.finish();
}

void KitchenEnv::restore_state(const uint8_t* data, std::size_t size) {
  state::Reader r(data, size, state::kEnvMagic, name_, name_ + ": restore_state");
  const auto [started, done] = r.episode_header(max_steps_);
  const int64_t elapsed = r.i64();
  if (elapsed < 0 || elapsed > max_steps_)
    r.fail("bad elapsed step count " + std::to_string(elapsed));
  const uint64_t seed = r.u64();
  const uint64_t mask = r.u64();
  if (mask >= (1u << kNumElements)) r.fail("bad completion mask " + std::to_string(mask));
  const uint64_t n = r.u64();
  if (n > static_cast<uint64_t>(kNumElements))
    r.fail("bad completion order length " + std::to_string(n));
  std::vector<int> order;
  uint64_t seen = 0;
  for (uint64_t i = 0; i < n; ++i) {
    const uint64_t e = r.u64();
    if (e >= static_cast<uint64_t>(kNumElements) || ((seen >> e) & 1u) || !((mask >> e) & 1u))
      r.fail("bad completion order entry " + std::to_string(e));
    seen |= 1ull << e;
    order.push_back(static_cast<int>(e));
  }
  if (seen != mask) r.fail("completion order does not match the completion mask");
  const state::MjState mj = state::read_mj_state(r, model_.get());
  r.expect_end();
  state::apply_mj_state(mj, model_.get(), data_.get());
  elapsed_ = static_cast<int>(elapsed);
  noise_seed_ = seed;
  completed_mask_ = static_cast<uint32_t>(mask);
  order_ = std::move(order);
  started_ = started;
  done_ = done;
}

}  // namespace dia::models
