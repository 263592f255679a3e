// Avoid: D3IL's "avoiding" task as DPPO fine-tunes it (TASKS.md; docs in models/README.md).
#pragma once

#include <array>
#include <string>

#include "models/env.h"
#include "models/mujoco_util.h"

namespace dia::models {

namespace avoid {
constexpr int kObsDim = 4;     // desired x, y, then actual x, y
constexpr int kActionDim = 2;  // delta added to the desired position
constexpr int kMaxEpisodeSteps = 100;  // 25 chunks of 4
constexpr int kSubsteps = 35;          // 1 ms MuJoCo steps per 35 ms env step
constexpr double kStartX = 0.525, kStartY = -0.28;
constexpr double kRodRadius = 0.01;
struct Obstacle {
  double x, y, r;
};
constexpr std::array<Obstacle, 6> kObstacles{{{0.5, -0.1, 0.03},
                                              {0.425, 0.08, 0.025},
                                              {0.575, 0.08, 0.025},
                                              {0.35, 0.26, 0.025},
                                              {0.5, 0.26, 0.025},
                                              {0.65, 0.26, 0.025}}};
constexpr std::array<double, 3> kRowY{{-0.1, 0.08, 0.26}};
constexpr double kRowWindow = 0.03;  // |y - row y| <= this latches the row's mode
constexpr double kGoalY = 0.4;
constexpr double kXMin = 0.2, kXMax = 0.8;  // outside: -0.1 per step
constexpr double kPenalty = -0.1;
constexpr double kSuccessThreshold = 2.0;  // best_reward_threshold_for_success

// The tracking plant (models/README.md "The tracking plant"): the servo does not follow
// the desired position itself but a reference that chases it as a second-order system,
//   r'' = omega^2 (desired(t - delay) - r) - 2 zeta omega r',  |r'| <= v_max,
// integrated every 1 ms substep, so the rod trails a moving target by about one env step
// and overshoots when the target stops, like D3IL's Panda under its Cartesian tracking
// controller. The defaults are fitted to D3IL's human demonstrations (TASKS.md).
struct TrackingParams {
  // Fitted by dia_avoid_plant_fit (models/README.md "The tracking plant").
  double omega = 13.0;  // rad/s
  double zeta = 0.08;
  double v_max = 0.0;  // m/s on the reference's speed; 0 = no limit
  // The reference chases the desired position as it was this many substeps ago (0..35:
  // a new desired position takes effect after the delay), the controller's dead time.
  int delay_substeps = 10;
};

enum class Plant { kTracking, kStiff };
enum class Timing { kD3il, kPost };
enum class CollisionCheck { kStep, kSubstep };
// From EnvOptions' strings; throws std::invalid_argument naming the bad value.
Plant plant_by_name(const std::string& name);
Timing timing_by_name(const std::string& name);
CollisionCheck collision_check_by_name(const std::string& name);

// The mode a row latches when the rod is at x (TASKS.md): row 0 -> 0/1, row 1 -> 2/3/4,
// row 2 -> 5..8. A value on a boundary goes to the upper mode.
int mode_of(int row, double x);
// The per-step reward from the latched state (TASKS.md order of precedence).
double reward_of(bool collided, double x, double y, int row3_mode);
}  // namespace avoid

// Step semantics (models/README.md "Avoid"). With timing "d3il" (the default) a step
// computes the observation (desired, actual) and the reward from the state before its
// substeps, then adds the action to the desired position and simulates 35 ms; the modes
// latch from the state after them (D3IL's check_mode). The collision of a step is found
// at its end boundary (or during its substeps with collision_check "substep") and is first
// penalised by the next step's reward, which describes that state. With timing "post" the
// observation, reward and collisions describe the state after the substeps and the modes
// latch after every substep within each row's window (dia's original Avoid, which also
// checked collisions every substep: timing "post", collision_check "substep").
class AvoidEnv final : public Env {
 public:
  explicit AvoidEnv(const EnvOptions& options = {});
  // For the plant fit (dia_avoid_plant_fit) and tests: another tracking plant.
  AvoidEnv(const EnvOptions& options, const avoid::TrackingParams& tracking);
  const std::string& name() const override { return name_; }
  int obs_dim() const override { return avoid::kObsDim; }
  int action_dim() const override { return avoid::kActionDim; }
  int max_episode_steps() const override { return max_steps_; }
  double best_reward_threshold_for_success() const override { return avoid::kSuccessThreshold; }
  std::vector<float> reset(uint64_t seed) override;
  StepResult step(const float* action, std::size_t action_size) override;
  std::vector<float> observation() const override;
  bool done() const override { return done_; }
  // The state: mjData (state_io.h MjState), the plant, timing and collision check, the
  // desired position, the tracking reference (position, velocity), the observation last
  // returned, the latched StepInfo (modes, collided, last step's collision/success/eef/
  // elapsed steps), started/done and the episode length. Avoid's reset has no
  // randomisation, so there is no RNG to save.
  std::vector<uint8_t> save_state() const override;
  void restore_state(const uint8_t* data, std::size_t size) override;
  using Env::restore_state;

  // For tests and the demonstrator: the rod's actual position, the desired position and
  // whether a rod-obstacle contact exists now.
  double actual_x() const { return data_->qpos[0]; }
  double actual_y() const { return data_->qpos[1]; }
  double desired_x() const { return desired_[0]; }
  double desired_y() const { return desired_[1]; }
  bool contact_now() const;
  const StepInfo& last_info() const { return info_; }
  avoid::Plant plant() const { return plant_; }
  avoid::Timing timing() const { return timing_; }
  const avoid::TrackingParams& tracking_params() const { return tracking_; }

 private:
  void latch_modes(bool row3_window);
  void advance_reference();  // one substep of the tracking reference, sets ctrl
  std::vector<float> current_observation() const;
  std::string name_ = "avoid";
  ModelPtr model_;
  DataPtr data_;
  int max_steps_;
  int rod_geom_ = -1;
  std::array<int, 6> obstacle_geom_{};
  avoid::Plant plant_;
  avoid::Timing timing_;
  avoid::CollisionCheck collision_check_;
  avoid::TrackingParams tracking_;
  std::array<double, 2> desired_{}, prev_desired_{};  // prev: before the last action
  int substep_ = 0;                                    // substeps into the current step
  std::array<double, 2> ref_{}, ref_vel_{};  // the tracking reference (stiff: unused)
  std::array<float, 4> obs_{};               // the observation last returned
  StepInfo info_;
  bool started_ = false, done_ = false;
};

}  // namespace dia::models
