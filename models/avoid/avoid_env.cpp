#include "models/avoid/avoid_env.h"

#include <cmath>
#include <stdexcept>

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

}  // namespace dia::models
