// Kitchen on the arm: D4RL's Franka Kitchen (relay policy learning's kitchen_multitask_v0,
// as kitchen-complete / -partial / -mixed run it) driven by the Panda of models/arms through
// D4RL's 9-D joint-velocity action (models/README.md "Kitchen on the arm").
//   observation (60): 9 robot joint positions, 21 object joint values, 30 goal values
//                     (zero but for the targets' slots of the object block, offset by 9);
//   action (9):       joint velocities in [-1, 1], x 2 (D4RL's act_amp) rad/s or m/s;
//   step:             40 substeps of 2 ms (80 ms, 12.5 Hz);
//   reward:           the number of target subtasks completed at this step (L2 distance of
//                     the element's observed values to D4RL's goal below 0.3), each target
//                     removed from those still to do once complete; the episode terminates
//                     when all four are complete, else is truncated at 280 steps.
// Tasks "kitchen" (microwave, kettle, light switch, slide cabinet) and "kitchen_mixed"
// (microwave, kettle, bottom burner, light switch), as for the gripper Kitchen
// (models/kitchen/kitchen_env.h), which `robot: gripper` keeps.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "models/arms/joint_velocity_control.h"
#include "models/arms/panda_arm.h"
#include "models/env.h"
#include "models/mujoco_util.h"

namespace dia::models {

namespace kitchen_arm {
// D4RL's seven elements. 0..5 are the gripper Kitchen's element indices (so
// StepInfo::completed and the flow plots mean the same bits); 6 is the hinge cabinet.
enum Element : int {
  kBottomBurner = 0,
  kTopBurner = 1,
  kLightSwitch = 2,
  kSlideCabinet = 3,
  kMicrowave = 4,
  kKettle = 5,
  kHingeCabinet = 6,
  kNumElements = 7
};
constexpr int kRobotDim = 9;    // panda_joint1..7, left and right finger (m, both >= 0)
constexpr int kObjectDim = 21;  // D4RL's object block (models/README.md lists it)
constexpr int kGoalDim = 30;    // D4RL's goal vector, indexed like robot + object block
constexpr int kObsDim = kRobotDim + kObjectDim + kGoalDim;  // 60
constexpr int kActionDim = 9;
constexpr int kMaxEpisodeSteps = 280;
constexpr int kSubsteps = 40;          // D4RL's frame_skip at its 2 ms timestep
constexpr double kActionScale = 2.0;   // D4RL's act_amp (act_mid 0)
constexpr double kThreshold = 0.3;     // D4RL's BONUS_THRESH
constexpr double kNoiseRatio = 0.1;    // D4RL's robot_noise_ratio
constexpr int kObjects = kRobotDim, kGoal = kRobotDim + kObjectDim;  // observation offsets
// Each element's slice of the object block (D4RL's OBS_ELEMENT_INDICES minus 9).
constexpr std::array<int, kNumElements> kSliceOffset = {2, 6, 8, 10, 13, 14, 11};
constexpr std::array<int, kNumElements> kSliceSize = {2, 2, 2, 1, 1, 7, 2};
// D4RL's OBS_ELEMENT_GOALS over the object block (zero where no element has a goal).
const std::array<double, kObjectDim>& goal_values();
// D4RL's franka_config pos_noise_amp for the 9 robot and 21 object values (times
// kNoiseRatio: the half-width of the uniform observation noise).
const std::array<double, kRobotDim + kObjectDim>& noise_amplitudes();
// D4RL's start pose of the 9 robot joints (fingers clipped into the Panda's 0..0.04 m).
const std::array<double, kRobotDim>& start_pose();
const std::array<std::string, kNumElements>& element_names();  // D4RL's names
// L2 distance of element e's slice of `objects` (kObjectDim values) to its goal.
double distance_to_goal(int e, const double* objects);
}  // namespace kitchen_arm

class KitchenArmEnv final : public Env {
 public:
  // task "kitchen" or "kitchen_mixed"; std::invalid_argument otherwise.
  explicit KitchenArmEnv(const std::string& task = "kitchen", const EnvOptions& options = {});
  const std::string& name() const override { return name_; }
  int obs_dim() const override { return kitchen_arm::kObsDim; }
  int action_dim() const override { return kitchen_arm::kActionDim; }
  int max_episode_steps() const override { return max_steps_; }
  // As the gripper Kitchen: full-task success per step (models/README.md "Kitchen").
  double best_reward_threshold_for_success() const override { return 0.25; }
  SuccessCriterion success_criterion() const override { return SuccessCriterion::kStepSuccess; }
  // D4RL's fixed start state; the seed drives the observation noise only.
  std::vector<float> reset(uint64_t seed) override;
  // A diverged step ends the episode with the pre-step state (as the gripper Kitchen).
  StepResult step(const float* action, std::size_t action_size) override;
  using Env::step;
  std::vector<float> observation() const override;
  bool done() const override { return done_; }
  std::vector<uint8_t> save_state() const override;
  void restore_state(const uint8_t* data, std::size_t size) override;
  using Env::restore_state;

  // For tests, demonstrators and statistics.
  const std::array<int, 4>& targets() const { return targets_; }
  bool is_target(int e) const;
  const std::vector<int>& completion_order() const { return order_; }
  bool completed(int e) const { return (completed_mask_ >> e) & 1u; }
  int targets_completed() const;
  // The noise-free object block and robot joint positions.
  std::array<double, kitchen_arm::kObjectDim> objects() const;
  std::array<double, kitchen_arm::kRobotDim> robot() const;
  const mjModel* model() const { return model_.get(); }
  const mjData* data() const { return data_.get(); }
  const panda::PandaArm& arm() const { return *arm_; }

 private:
  // Robot and object values as observed (noise added): D4RL steps from and rewards these.
  void observed(double* v) const;
  std::string name_;
  ModelPtr model_;
  DataPtr data_;
  std::unique_ptr<panda::PandaArm> arm_;
  std::unique_ptr<panda::JointVelocityController> control_;
  int max_steps_;
  std::array<int, 4> targets_{};
  // qpos address of each object-block slot, -1 for D4RL's slots dia does not simulate.
  std::array<int, kitchen_arm::kObjectDim> obj_qpos_{};
  uint64_t noise_seed_ = 0;
  int elapsed_ = 0;
  uint32_t completed_mask_ = 0;
  std::vector<int> order_;
  bool started_ = false, done_ = false;
  std::vector<double> pre_qpos_, pre_qvel_, pre_act_;
};

}  // namespace dia::models
