#include "models/avoid/avoid_env.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "models/state_io.h"

namespace dia::models::scenes {
extern const char* const kAvoidSceneXml;
}

namespace dia::models {

namespace avoid {
int mode_of(int row, double x) {
  switch (row) {
    case 0: return x < 0.5 ? 0 : 1;
    case 1: return x < 0.425 ? 2 : (x < 0.575 ? 3 : 4);
    case 2: return x < 0.35 ? 5 : (x < 0.5 ? 6 : (x < 0.65 ? 7 : 8));
    default: throw std::invalid_argument("avoid::mode_of: row must be 0, 1 or 2");
  }
}

Plant plant_by_name(const std::string& name) {
  if (name == "tracking") return Plant::kTracking;
  if (name == "stiff") return Plant::kStiff;
  throw std::invalid_argument("avoid: unknown plant '" + name + "' (tracking or stiff)");
}
Timing timing_by_name(const std::string& name) {
  if (name == "d3il") return Timing::kD3il;
  if (name == "post") return Timing::kPost;
  throw std::invalid_argument("avoid: unknown timing '" + name + "' (d3il or post)");
}
CollisionCheck collision_check_by_name(const std::string& name) {
  if (name == "step") return CollisionCheck::kStep;
  if (name == "substep") return CollisionCheck::kSubstep;
  throw std::invalid_argument("avoid: unknown collision_check '" + name + "' (step or substep)");
}

double reward_of(bool collided, double x, double y, int row3_mode) {
  if (collided) return kPenalty;
  if (x < kXMin || x > kXMax) return kPenalty;
  return (row3_mode == 5 ? 1.0 : 0.0) + (y > kGoalY ? 1.0 : 0.0);
}
}  // namespace avoid

namespace {
// One compiled model per process, shared read-only by every AvoidEnv (thread-safe
// initialisation of a function-local static).
ModelPtr avoid_model() {
  static const ModelPtr m = compile_mjcf("avoid", scenes::kAvoidSceneXml);
  return m;
}
}  // namespace

AvoidEnv::AvoidEnv(const EnvOptions& options) : AvoidEnv(options, avoid::TrackingParams{}) {}

AvoidEnv::AvoidEnv(const EnvOptions& options, const avoid::TrackingParams& tracking)
    : model_(avoid_model()),
      data_(make_data(model_.get())),
      max_steps_(options.max_episode_steps > 0 ? options.max_episode_steps
                                               : avoid::kMaxEpisodeSteps),
      plant_(avoid::plant_by_name(options.plant)),
      timing_(avoid::timing_by_name(options.timing)),
      collision_check_(avoid::collision_check_by_name(options.collision_check)),
      tracking_(tracking) {
  if (!(tracking.omega > 0) || !(tracking.zeta > 0) || !(tracking.v_max >= 0) ||
      !std::isfinite(tracking.omega) || !std::isfinite(tracking.zeta) || !std::isfinite(tracking.v_max)) {
    throw std::invalid_argument("avoid: tracking parameters must be finite, omega and zeta > 0, v_max >= 0");
  }
  // Semi-implicit Euler on the reference is stable and accurate for omega dt << 1.
  if (tracking.delay_substeps < 0 || tracking.delay_substeps > avoid::kSubsteps) {
    throw std::invalid_argument("avoid: tracking delay must be 0..35 substeps");
  }
  if (tracking.omega * model_->opt.timestep > 0.2) {
    throw std::invalid_argument("avoid: tracking omega too large for the 1 ms substep");
  }
  const mjModel* m = model_.get();
  rod_geom_ = require_id(m, mjOBJ_GEOM, "rod");
  for (int k = 0; k < 6; ++k) {
    obstacle_geom_[static_cast<std::size_t>(k)] =
        require_id(m, mjOBJ_GEOM, ("obstacle_" + std::to_string(k)).c_str());
  }
}

std::vector<float> AvoidEnv::reset(uint64_t /*seed: Avoid has no randomisation*/) {
  mj_resetData(model_.get(), data_.get());
  data_->qpos[0] = avoid::kStartX;
  data_->qpos[1] = avoid::kStartY;
  desired_ = {avoid::kStartX, avoid::kStartY};
  prev_desired_ = desired_;
  substep_ = 0;
  ref_ = desired_;
  ref_vel_ = {0.0, 0.0};
  data_->ctrl[0] = desired_[0];
  data_->ctrl[1] = desired_[1];
  mj_forward(model_.get(), data_.get());
  info_ = StepInfo{};
  info_.eef_x = static_cast<float>(actual_x());
  info_.eef_y = static_cast<float>(actual_y());
  latch_modes(timing_ == avoid::Timing::kPost);
  started_ = true;
  done_ = false;
  const std::vector<float> o = current_observation();
  std::copy(o.begin(), o.end(), obs_.begin());
  return o;
}

std::vector<float> AvoidEnv::current_observation() const {
  return {static_cast<float>(desired_[0]), static_cast<float>(desired_[1]),
          static_cast<float>(actual_x()), static_cast<float>(actual_y())};
}

std::vector<float> AvoidEnv::observation() const { return {obs_.begin(), obs_.end()}; }

void AvoidEnv::advance_reference() {
  if (plant_ == avoid::Plant::kStiff) {
    data_->ctrl[0] = desired_[0];
    data_->ctrl[1] = desired_[1];
    return;
  }
  const double dt = model_->opt.timestep, w = tracking_.omega, z = tracking_.zeta;
  const auto& target = substep_ < tracking_.delay_substeps ? prev_desired_ : desired_;
  for (int k = 0; k < 2; ++k) {
    const double acc = w * w * (target[k] - ref_[k]) - 2.0 * z * w * ref_vel_[k];
    ref_vel_[k] += acc * dt;
  }
  if (tracking_.v_max > 0) {
    const double v = std::hypot(ref_vel_[0], ref_vel_[1]);
    if (v > tracking_.v_max) {
      ref_vel_[0] *= tracking_.v_max / v;
      ref_vel_[1] *= tracking_.v_max / v;
    }
  }
  for (int k = 0; k < 2; ++k) {
    ref_[k] += ref_vel_[k] * dt;
    data_->ctrl[k] = ref_[k];
  }
}

bool AvoidEnv::contact_now() const {
  for (int c = 0; c < data_->ncon; ++c) {
    const mjContact& con = data_->contact[c];
    const int other = con.geom1 == rod_geom_ ? con.geom2 : (con.geom2 == rod_geom_ ? con.geom1 : -1);
    if (other < 0 || con.dist > 0) continue;
    for (int g : obstacle_geom_) {
      if (g == other) return true;
    }
  }
  return false;
}

void AvoidEnv::latch_modes(bool row3_window) {
  const double x = actual_x(), y = actual_y();
  for (int row = 0; row < 3; ++row) {
    auto& mode = info_.modes[static_cast<std::size_t>(row)];
    if (mode >= 0) continue;
    const double ry = avoid::kRowY[static_cast<std::size_t>(row)];
    // D3IL latches row 3 the first time y >= 0.26, rows 1 and 2 within +-0.03 of the row.
    const bool in = (row == 2 && !row3_window) ? y >= ry : std::fabs(y - ry) <= avoid::kRowWindow;
    if (in) mode = static_cast<int8_t>(avoid::mode_of(row, x));
  }
}

StepResult AvoidEnv::step(const float* action, std::size_t action_size) {
  if (!started_) throw std::logic_error("avoid: step() before reset()");
  if (done_) throw std::logic_error("avoid: step() after the episode ended; call reset()");
  if (action_size != static_cast<std::size_t>(avoid::kActionDim) || action == nullptr) {
    throw std::invalid_argument("avoid: action must have 2 values, got " +
                                std::to_string(action_size));
  }
  if (!std::isfinite(action[0]) || !std::isfinite(action[1])) {
    throw std::invalid_argument("avoid: non-finite action");
  }
  const bool d3il = timing_ == avoid::Timing::kD3il;
  const bool per_substep = collision_check_ == avoid::CollisionCheck::kSubstep;
  StepResult r;
  if (d3il) {
    // D3IL's gym wrapper: observation and reward of the state before the substeps. The
    // latched collision holds every contact found up to this step's start.
    r.obs = current_observation();
    r.reward = avoid::reward_of(info_.collided, actual_x(), actual_y(), info_.modes[2]);
  }
  prev_desired_ = desired_;
  desired_[0] += action[0];
  desired_[1] += action[1];
  info_.collision = false;
  for (int s = 0; s < avoid::kSubsteps; ++s) {
    substep_ = s;
    advance_reference();
    mj_step(model_.get(), data_.get());
    // mj_step runs collision detection before integrating, so d->contact describes the
    // state at the start of this substep; the final state is covered by mj_forward below.
    if (per_substep && contact_now()) info_.collision = true;
    // dia's original timing latches the modes after every substep, so a fast crossing of
    // a row's +-0.03 window cannot be skipped; D3IL checks once per step (below).
    if (!d3il) latch_modes(true);
  }
  mj_forward(model_.get(), data_.get());  // contacts of the final state
  check_sim_warnings("avoid", data_.get());
  if (contact_now()) info_.collision = true;
  latch_modes(!d3il);
  if (!d3il) {
    // Decision (models/README.md): the step on which a contact first occurs is already
    // penalised; "earlier in the episode" includes the current step.
    info_.collided = info_.collided || info_.collision;
    r.reward = avoid::reward_of(info_.collided, actual_x(), actual_y(), info_.modes[2]);
    r.obs = current_observation();
  } else {
    // Penalised from the next step on, whose reward describes this state (D3IL).
    info_.collided = info_.collided || info_.collision;
  }
  ++info_.elapsed_steps;
  info_.eef_x = static_cast<float>(actual_x());
  info_.eef_y = static_cast<float>(actual_y());
  info_.success = r.reward >= avoid::kSuccessThreshold;
  r.info = info_;
  r.terminated = false;  // Avoid never terminates early
  r.truncated = info_.elapsed_steps >= max_steps_;
  done_ = r.truncated;
  std::copy(r.obs.begin(), r.obs.end(), obs_.begin());
  return r;
}

std::vector<uint8_t> AvoidEnv::save_state() const {
  state::Writer w(state::kEnvMagic, name_);
  w.episode_header(max_steps_, started_, done_);
  w.u64(static_cast<uint64_t>(plant_));
  w.u64(static_cast<uint64_t>(timing_));
  w.u64(static_cast<uint64_t>(collision_check_));
  w.f64(tracking_.omega);
  w.f64(tracking_.zeta);
  w.f64(tracking_.v_max);
  w.i64(tracking_.delay_substeps);
  state::write_mj_state(w, model_.get(), data_.get());
  w.f64(desired_[0]);
  w.f64(desired_[1]);
  for (double v : prev_desired_) w.f64(v);
  for (double v : ref_) w.f64(v);
  for (double v : ref_vel_) w.f64(v);
  for (float v : obs_) w.f64(v);
  w.u64(info_.success ? 1 : 0);
  w.u64(info_.collision ? 1 : 0);
  w.u64(info_.collided ? 1 : 0);
  for (int8_t m : info_.modes) w.i64(m);
  w.f64(info_.eef_x);
  w.f64(info_.eef_y);
  w.i64(info_.elapsed_steps);
  return w.finish();
}

void AvoidEnv::restore_state(const uint8_t* data, std::size_t size) {
  state::Reader r(data, size, state::kEnvMagic, name_, "avoid: restore_state");
  const auto [started, done] = r.episode_header(max_steps_);
  // The plant and the step semantics are the env's configuration, not its state: a
  // buffer from an env configured otherwise is rejected.
  if (r.u64() != static_cast<uint64_t>(plant_)) r.fail("saved with another plant");
  if (r.u64() != static_cast<uint64_t>(timing_)) r.fail("saved with another timing");
  if (r.u64() != static_cast<uint64_t>(collision_check_)) r.fail("saved with another collision check");
  const double om = r.f64(), ze = r.f64(), vm = r.f64();
  const int64_t de = r.i64();
  if (om != tracking_.omega || ze != tracking_.zeta || vm != tracking_.v_max || de != tracking_.delay_substeps) {
    r.fail("saved with other tracking parameters");
  }
  const state::MjState mj = state::read_mj_state(r, model_.get());
  std::array<double, 2> desired{}, prev_desired{}, ref{}, ref_vel{};
  std::array<float, 4> obs{};
  for (auto* a : {&desired, &prev_desired, &ref, &ref_vel}) {
    for (auto& v : *a) {
      v = r.f64();
      if (!std::isfinite(v)) r.fail("desired position or tracking reference is not finite");
    }
  }
  for (auto& v : obs) {
    const double x = r.f64();
    if (!std::isfinite(x)) r.fail("observation is not finite");
    v = static_cast<float>(x);
  }
  StepInfo info;
  info.success = r.flag("success");
  info.collision = r.flag("collision");
  info.collided = r.flag("collided");
  for (int row = 0; row < 3; ++row) {
    const int64_t m = r.i64();
    // Row 0 latches 0/1, row 1 2..4, row 2 5..8 (mode_of).
    const int64_t lo = row == 0 ? 0 : (row == 1 ? 2 : 5), hi = row == 0 ? 1 : (row == 1 ? 4 : 8);
    if (m != -1 && (m < lo || m > hi)) r.fail("bad mode " + std::to_string(m) + " in row " + std::to_string(row));
    info.modes[static_cast<std::size_t>(row)] = static_cast<int8_t>(m);
  }
  const double ex = r.f64(), ey = r.f64();
  if (!std::isfinite(ex) || !std::isfinite(ey)) r.fail("eef position is not finite");
  info.eef_x = static_cast<float>(ex);
  info.eef_y = static_cast<float>(ey);
  const int64_t elapsed = r.i64();
  if (elapsed < 0 || elapsed > max_steps_) r.fail("bad elapsed step count " + std::to_string(elapsed));
  info.elapsed_steps = static_cast<int>(elapsed);
  r.expect_end();
  // Validated: apply.
  state::apply_mj_state(mj, model_.get(), data_.get());
  desired_ = desired;
  prev_desired_ = prev_desired;
  ref_ = ref;
  ref_vel_ = ref_vel;
  obs_ = obs;
  info_ = info;
  started_ = started;
  done_ = done;
}

}  // namespace dia::models
