#include "models/kitchen/kitchen_arm_env.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "models/kitchen/kitchen_env.h"
#include "models/state_io.h"

namespace dia::models::scenes {
extern const char* const kKitchenArmSceneXml;
}

namespace dia::models {

namespace kitchen_arm {

const std::array<double, kObjectDim>& goal_values() {
  // models/README.md "Kitchen on the arm": D4RL's goals, slot by slot.
  static const std::array<double, kObjectDim> g = {
      0,     0,     -0.88, -0.01, 0,    0, -0.92, -0.01, -0.69, -0.05, 0.37,
      0,     1.45,  -0.75, -0.23, 0.75, 1.62, 0.99, 0,     0,     -0.06};
  return g;
}

const std::array<double, kRobotDim + kObjectDim>& noise_amplitudes() {
  static const std::array<double, kRobotDim + kObjectDim> a = [] {
    // D4RL's pos_noise_amp: 0.1 for the robot joints; per object slot as listed.
    const double obj[kObjectDim] = {0.005,  0.005,  0.0005, 0.0005, 0.0005, 0.0005, 0.0005,
                                    0.0005, 0.005,  0.005,  0.005,  0.1,    0.1,    0.1,
                                    0.005,  0.005,  0.005,  0.1,    0.1,    0.1,    0.005};
    std::array<double, kRobotDim + kObjectDim> r{};
    for (int k = 0; k < kRobotDim; ++k) r[k] = kNoiseRatio * 0.1;
    for (int k = 0; k < kObjectDim; ++k) r[kRobotDim + k] = kNoiseRatio * obj[k];
    return r;
  }();
  return a;
}

const std::array<double, kRobotDim>& start_pose() {
  // D4RL's init_qpos for the robot, to 4 decimals; its first finger value (0.0479) is
  // outside the Panda's 0..0.04 m and is clipped, as D4RL's reset clips to its bounds.
  static const std::array<double, kRobotDim> q = {0.1484, -1.7685, 1.8439, -2.4769, 0.2603,
                                                  0.7125, 1.5952,  0.04,   0.0371};
  return q;
}

const std::array<std::string, kNumElements>& element_names() {
  static const std::array<std::string, kNumElements> n = {
      "bottom burner", "top burner", "light switch", "slide cabinet",
      "microwave",     "kettle",     "hinge cabinet"};
  return n;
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

}  // namespace kitchen_arm

namespace {

using namespace kitchen_arm;

ModelPtr kitchen_arm_model() {
  static const ModelPtr m = compile_mjcf("kitchen_arm", scenes::kKitchenArmSceneXml,
                                         {{"panda.xml", panda::panda_xml()}});
  return m;
}

// The joint behind each object-block slot (nullptr: D4RL's burner and light values, which
// dia does not simulate; they read 0). The kettle's free joint fills slots 14..20.
const char* const kSlotJoint[15] = {"knob_br", nullptr, "knob_bl",     nullptr,      "knob_tr",
                                    nullptr,   "knob_tl", nullptr,     "light_switch", nullptr,
                                    "slide_cabinet", "hinge_left", "hinge_right", "microwave",
                                    "kettle"};

// Uniform noise in [-1, 1) from (seed, step, index) only, as the gripper Kitchen's.
double noise_unit(uint64_t seed, int step, int index) {
  uint64_t x = derive_seed(seed, static_cast<uint64_t>(step), static_cast<uint64_t>(index));
  return static_cast<double>(x >> 11) * 0x1.0p-52 - 1.0;
}

std::string state_name(const std::string& task) { return task + "/panda"; }

}  // namespace

KitchenArmEnv::KitchenArmEnv(const std::string& task, const EnvOptions& options)
    : name_(task),
      model_(kitchen_arm_model()),
      data_(make_data(model_.get())),
      max_steps_(options.max_episode_steps > 0 ? options.max_episode_steps : kMaxEpisodeSteps),
      targets_(kitchen::targets_of(task)) {
  const mjModel* m = model_.get();
  arm_ = std::make_unique<panda::PandaArm>(m);
  control_ = std::make_unique<panda::JointVelocityController>(arm_.get());
  for (int s = 0; s < 15; ++s) {
    if (kSlotJoint[s] == nullptr) {
      obj_qpos_[s] = -1;
      continue;
    }
    const int adr = m->jnt_qposadr[require_id(m, mjOBJ_JOINT, kSlotJoint[s])];
    if (s < 14) {
      obj_qpos_[s] = adr;
    } else {
      for (int k = 0; k < 7; ++k) obj_qpos_[14 + k] = adr + k;
    }
  }
  pre_qpos_.resize(static_cast<std::size_t>(m->nq));
  pre_qvel_.resize(static_cast<std::size_t>(m->nv));
  pre_act_.resize(static_cast<std::size_t>(m->na));
}

bool KitchenArmEnv::is_target(int e) const {
  return std::find(targets_.begin(), targets_.end(), e) != targets_.end();
}

int KitchenArmEnv::targets_completed() const {
  int n = 0;
  for (int e : targets_) n += completed(e) ? 1 : 0;
  return n;
}

std::array<double, kObjectDim> KitchenArmEnv::objects() const {
  std::array<double, kObjectDim> o{};
  for (int s = 0; s < kObjectDim; ++s) o[s] = obj_qpos_[s] < 0 ? 0.0 : data_->qpos[obj_qpos_[s]];
  return o;
}

std::array<double, kRobotDim> KitchenArmEnv::robot() const { return arm_->positions(data_.get()); }

void KitchenArmEnv::observed(double* v) const {
  const auto q = robot();
  const auto obj = objects();
  const auto& amp = noise_amplitudes();
  for (int k = 0; k < kRobotDim; ++k) v[k] = q[k];
  for (int k = 0; k < kObjectDim; ++k) v[kRobotDim + k] = obj[k];
  for (int k = 0; k < kRobotDim + kObjectDim; ++k)
    v[k] += amp[k] * noise_unit(noise_seed_, elapsed_, k);
}

std::vector<float> KitchenArmEnv::reset(uint64_t seed) {
  mjData* d = data_.get();
  const mjModel* m = model_.get();
  // D4RL's reset: one fixed state (the scene's elements at rest, the arm at D4RL's start).
  mj_resetData(m, d);
  const auto& q = start_pose();
  for (int j = 0; j < kRobotDim; ++j) d->qpos[arm_->qpos(j)] = q[j];
  mj_forward(m, d);
  noise_seed_ = seed;
  elapsed_ = 0;
  completed_mask_ = 0;
  order_.clear();
  started_ = true;
  done_ = false;
  return observation();
}

std::vector<float> KitchenArmEnv::observation() const {
  double v[kRobotDim + kObjectDim];
  observed(v);
  std::vector<float> o(kObsDim, 0.f);
  for (int k = 0; k < kRobotDim + kObjectDim; ++k) o[k] = static_cast<float>(v[k]);
  // D4RL's goal vector: the targets' goals in their slots (offset by the 9 robot values),
  // zero elsewhere; no noise.
  const auto& g = goal_values();
  for (int el : targets_)
    for (int k = 0; k < kSliceSize[el]; ++k) {
      const int s = kSliceOffset[el] + k;
      o[kGoal + kRobotDim + s] = static_cast<float>(g[s]);
    }
  return o;
}

StepResult KitchenArmEnv::step(const float* action, std::size_t action_size) {
  if (!started_) throw std::logic_error(name_ + ": step() before reset()");
  if (done_) throw std::logic_error(name_ + ": step() after the episode ended; call reset()");
  if (action_size != static_cast<std::size_t>(kActionDim) || action == nullptr)
    throw std::invalid_argument(name_ + ": action must have 9 values, got " +
                                std::to_string(action_size));
  for (int k = 0; k < kActionDim; ++k)
    if (!std::isfinite(action[k]))
      throw std::invalid_argument(name_ + ": non-finite action value at dim " + std::to_string(k));
  mjData* d = data_.get();
  const mjModel* m = model_.get();
  // D4RL's Robot_VelAct: velocity = clip(a) x act_amp; the position target is the last
  // observation's (noisy) joint positions + velocity x step duration, clipped to the
  // ranges. The joint-velocity controller ramps to it (models/README.md "Kitchen on the arm").
  double last[kRobotDim + kObjectDim], vel[kRobotDim];
  observed(last);
  for (int k = 0; k < kActionDim; ++k)
    vel[k] = kActionScale * std::clamp(static_cast<double>(action[k]), -1.0, 1.0);
  const double dt = m->opt.timestep;
  control_->command(last, vel, kSubsteps * dt);
  const double pre_time = d->time;
  std::copy(d->qpos, d->qpos + m->nq, pre_qpos_.begin());
  std::copy(d->qvel, d->qvel + m->nv, pre_qvel_.begin());
  std::copy(d->act, d->act + m->na, pre_act_.begin());
  panda::step_controlled(m, d, kSubsteps, [&](int s) { control_->apply(m, d, s * dt); });
  ++elapsed_;
  const bool diverged = sim_diverged(d);
  if (diverged) {
    std::copy(pre_qpos_.begin(), pre_qpos_.end(), d->qpos);
    std::copy(pre_qvel_.begin(), pre_qvel_.end(), d->qvel);
    std::copy(pre_act_.begin(), pre_act_.end(), d->act);
    d->time = pre_time;
    for (auto& w : d->warning) w.number = w.lastinfo = 0;
  }
  // Positions only: the observation reads joint values, the info the TCP position.
  mj_kinematics(m, d);
  int newly = 0;
  if (!diverged) {
    // D4RL checks the observed (noisy) object values against the goal, and removes each
    // completed task from those still to do. Non-targets are recorded, never rewarded.
    double v[kRobotDim + kObjectDim];
    observed(v);
    for (int e = 0; e < kNumElements; ++e) {
      if (completed(e) || distance_to_goal(e, v + kRobotDim) >= kThreshold) continue;
      completed_mask_ |= 1u << e;
      order_.push_back(e);
      if (is_target(e)) ++newly;
    }
  }
  StepResult r;
  r.obs = observation();
  r.reward = newly;
  r.info.diverged = diverged;
  r.info.success = targets_completed() == 4;
  const auto tcp = arm_->tcp_pose(d);
  r.info.eef_x = static_cast<float>(tcp.p[0]);
  r.info.eef_y = static_cast<float>(tcp.p[1]);
  r.info.elapsed_steps = elapsed_;
  r.info.completed = completed_mask_;
  r.terminated = diverged || r.info.success;  // D4RL: TERMINATE_ON_TASK_COMPLETE
  r.truncated = !r.terminated && elapsed_ >= max_steps_;
  done_ = r.terminated || r.truncated;
  return r;
}

std::vector<uint8_t> KitchenArmEnv::save_state() const {
  state::Writer w(state::kEnvMagic, state_name(name_));
  w.episode_header(max_steps_, started_, done_);
  w.i64(elapsed_);
  w.u64(noise_seed_);
  w.u64(completed_mask_);
  w.u64(order_.size());
  for (int e : order_) w.u64(static_cast<uint64_t>(e));
  state::write_mj_state(w, model_.get(), data_.get());
  return w.finish();
}

void KitchenArmEnv::restore_state(const uint8_t* data, std::size_t size) {
  state::Reader r(data, size, state::kEnvMagic, state_name(name_), name_ + ": restore_state");
  const auto [started, done] = r.episode_header(max_steps_);
  const int64_t elapsed = r.i64();
  if (elapsed < 0 || elapsed > max_steps_) r.fail("bad elapsed step count " + std::to_string(elapsed));
  const uint64_t seed = r.u64();
  const uint64_t mask = r.u64();
  if (mask >= (1u << kNumElements)) r.fail("bad completion mask " + std::to_string(mask));
  const uint64_t n = r.u64();
  if (n > static_cast<uint64_t>(kNumElements)) r.fail("bad completion order length " + std::to_string(n));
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
