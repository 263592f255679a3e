// Lift: robomimic's Lift with a floating two-finger gripper as the Panda's stand-in
// (TASKS.md; docs in models/README.md).
#pragma once

#include <array>

#include "models/env.h"
#include "models/mujoco_util.h"

namespace dia::models {

namespace lift {
constexpr int kObsDim = 19;
constexpr int kActionDim = 7;  // dpos (3), drot axis-angle (3), gripper (1); each in [-1, 1]
constexpr int kMaxEpisodeSteps = 300;
constexpr int kSubsteps = 25;          // 2 ms MuJoCo steps per 50 ms (20 Hz) control step
constexpr double kPosScale = 0.05;     // m per unit action
constexpr double kRotScale = 0.5;      // rad per unit action
constexpr double kTableTop = 0.8;
constexpr double kLiftHeight = 0.04;   // success: cube centre this far above the table top
constexpr double kFingerOpen = 0.04;   // finger joint travel (each side)
// Observation layout (offsets into the 19 values).
constexpr int kEefPos = 0, kEefQuat = 3, kGripperQpos = 7, kCubePos = 9, kCubeQuat = 12,
              kGripperToCube = 16;
}  // namespace lift

class LiftEnv final : public Env {
 public:
  explicit LiftEnv(const EnvOptions& options = {});
  ~LiftEnv() override;
  const std::string& name() const override { return name_; }
  int obs_dim() const override { return lift::kObsDim; }
  int action_dim() const override { return lift::kActionDim; }
  int max_episode_steps() const override { return max_steps_; }
  double best_reward_threshold_for_success() const override { return 1.0; }
  std::vector<float> reset(uint64_t seed) override;
  StepResult step(const float* action, std::size_t action_size) override;
  std::vector<float> observation() const override;
  bool done() const override { return done_; }
  // The state: mjData (state_io.h MjState), the episode's cube (half size and the model
  // fields reset() sets from it: geom_size, geom_rbound, body_mass, body_inertia), the
  // servo's target pose, the step counter, started/done and the episode length. reset()
  // draws all its randomness from a fresh Rng(seed), so no RNG state outlives it.
  std::vector<uint8_t> save_state() const override;
  void restore_state(const uint8_t* data, std::size_t size) override;
  using Env::restore_state;

  // For tests and the demonstrators.
  double cube_half_size() const { return half_size_; }
  double cube_z() const;
  bool success_now() const { return cube_z() > lift::kTableTop + lift::kLiftHeight; }
  // Puts the cube at (x, y, z) with yaw about z, at rest (tests: drop it and watch it
  // settle). Keeps the episode running.
  void set_cube_pose(double x, double y, double z, double yaw);
  const mjModel* model() const { return model_; }
  const mjData* data() const { return data_.get(); }

 private:
  void apply_servo_forces();
  std::string name_ = "lift";
  ModelPtr shared_;   // the compiled scene
  mjModel* model_;    // this env's copy: the cube's size changes per episode
  DataPtr data_;
  int max_steps_;
  int cube_body_, cube_geom_, gripper_body_, finger_l_body_, finger_r_body_;
  int cube_qpos_, gripper_qpos_, gripper_dof_, finger_l_qpos_, finger_r_qpos_;
  double half_size_ = 0.021;
  std::array<double, 3> target_pos_{};
  std::array<double, 4> target_quat_{};  // MuJoCo order w, x, y, z
  int elapsed_ = 0;
  bool started_ = false, done_ = false;
};

}  // namespace dia::models
