#include "models/avoid/avoid_env.h"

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

AvoidEnv::AvoidEnv(const EnvOptions& options)
    : model_(avoid_model()),
      data_(make_data(model_.get())),
      max_steps_(options.max_episode_steps > 0 ? options.max_episode_steps
                                               : avoid::kMaxEpisodeSteps) {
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
  data_->ctrl[0] = desired_[0];
  data_->ctrl[1] = desired_[1];
  mj_forward(model_.get(), data_.get());
  info_ = StepInfo{};
  info_.eef_x = static_cast<float>(actual_x());
  info_.eef_y = static_cast<float>(actual_y());
  latch_modes();
  started_ = true;
  done_ = false;
  return observation();
}

std::vector<float> AvoidEnv::observation() const {
  return {static_cast<float>(desired_[0]), static_cast<float>(desired_[1]),
          static_cast<float>(actual_x()), static_cast<float>(actual_y())};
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

void AvoidEnv::latch_modes() {
  const double x = actual_x(), y = actual_y();
  for (int row = 0; row < 3; ++row) {
    auto& mode = info_.modes[static_cast<std::size_t>(row)];
    if (mode < 0 && std::fabs(y - avoid::kRowY[static_cast<std::size_t>(row)]) <= avoid::kRowWindow) {
      mode = static_cast<int8_t>(avoid::mode_of(row, x));
    }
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
  desired_[0] += action[0];
  desired_[1] += action[1];
  data_->ctrl[0] = desired_[0];
  data_->ctrl[1] = desired_[1];
  info_.collision = false;
  // Contacts and modes are checked after every 1 ms substep, so neither a brief touch nor
  // a fast crossing of a row's +-0.03 window can be skipped between env steps.
  for (int s = 0; s < avoid::kSubsteps; ++s) {
    mj_step(model_.get(), data_.get());
    // mj_step runs collision detection before integrating, so d->contact describes the
    // state at the start of this substep; the final state is covered by mj_forward below.
    if (contact_now()) info_.collision = true;
    latch_modes();
  }
  mj_forward(model_.get(), data_.get());  // contacts of the final state
  check_sim_warnings("avoid", data_.get());
  if (contact_now()) info_.collision = true;
  latch_modes();
  // Decision (models/README.md): the step on which a contact first occurs is already
  // penalised; "earlier in the episode" includes the current step.
  info_.collided = info_.collided || info_.collision;
  ++info_.elapsed_steps;
  info_.eef_x = static_cast<float>(actual_x());
  info_.eef_y = static_cast<float>(actual_y());

  StepResult r;
  r.reward = avoid::reward_of(info_.collided, actual_x(), actual_y(), info_.modes[2]);
  info_.success = r.reward >= avoid::kSuccessThreshold;
  r.info = info_;
  r.terminated = false;  // Avoid never terminates early
  r.truncated = info_.elapsed_steps >= max_steps_;
  done_ = r.truncated;
  r.obs = observation();
  return r;
}

std::vector<uint8_t> AvoidEnv::save_state() const {
  state::Writer w(state::kEnvMagic, name_);
  w.episode_header(max_steps_, started_, done_);
  state::write_mj_state(w, model_.get(), data_.get());
  w.f64(desired_[0]);
  w.f64(desired_[1]);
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
  const state::MjState mj = state::read_mj_state(r, model_.get());
  std::array<double, 2> desired{};
  for (auto& v : desired) {
    v = r.f64();
    if (!std::isfinite(v)) r.fail("desired position is not finite");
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
  info_ = info;
  started_ = started;
  done_ = done;
}

}  // namespace dia::models
