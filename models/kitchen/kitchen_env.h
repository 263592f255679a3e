// Kitchen: D4RL's Franka Kitchen (relay policy learning's kitchen_multitask) with a
// floating two-finger gripper as the Franka's stand-in (TASKS.md "Franka Kitchen-like";
// docs in models/README.md). Six elements, four of them targets per task:
//   "kitchen"       (D4RL kitchen-complete / kitchen-partial): microwave, kettle,
//                   light switch, slide cabinet;
//   "kitchen_mixed" (D4RL kitchen-mixed): microwave, kettle, bottom burner, light switch.
// A subtask is complete when the L2 distance of its element's joint values to the goal is
// below 0.3 (D4RL's BONUS_THRESH); the reward of a step is the number of target subtasks
// completed for the first time at that step; the episode terminates once all four targets
// are complete (D4RL's TERMINATE_ON_TASK_COMPLETE) and is truncated at 280 steps.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "models/env.h"
#include "models/mujoco_util.h"

namespace dia::models {

namespace kitchen {
// The manipulable elements, in D4RL's order of the object block.
enum Element : int {
  kBottomBurner = 0,
  kTopBurner = 1,
  kLightSwitch = 2,
  kSlideCabinet = 3,
  kMicrowave = 4,
  kKettle = 5,
  kNumElements = 6
};
// D4RL's element names ("bottom burner", ...), and short labels for demo orders
// ("bburner", "tburner", "light", "slide", "microwave", "kettle").
const std::array<std::string, kNumElements>& element_names();
const std::array<std::string, kNumElements>& element_labels();

constexpr int kRobotDim = 5;  // eef x, y, z; finger joints (left +, right -) as the Panda's
constexpr int kObjectDim =
    12;  // one joint per element, the kettle's free joint (pos, quat w x y z)
constexpr int kObsDim = kRobotDim + 2 * kObjectDim;  // robot, objects, goal (D4RL: 9 + 21 + 30)
constexpr int kActionDim = 4;  // dpos (3) x kPosScale, gripper (1): -1 open, +1 closed
constexpr int kMaxEpisodeSteps = 280;
constexpr int kSubsteps = 40;         // 2 ms MuJoCo steps per 80 ms (12.5 Hz) control step
constexpr double kPosScale = 0.04;    // m per unit action and step
constexpr double kFingerOpen = 0.03;  // finger joint travel (each side)
constexpr double kThreshold = 0.3;    // D4RL's BONUS_THRESH (L2 over the element's slice)
constexpr double kObsNoise = 0.01;    // uniform +-0.01 on robot and object values (D4RL: 0.1 x 0.1)
// Offsets into the observation.
constexpr int kEefPos = 0, kFingerQpos = 3, kObjects = kRobotDim, kGoal = kRobotDim + kObjectDim;
// Each element's slice of the object block (offset, size).
constexpr std::array<int, kNumElements> kSliceOffset = {0, 1, 2, 3, 4, 5};
constexpr std::array<int, kNumElements> kSliceSize = {1, 1, 1, 1, 1, 7};
// Goal values (joint units: rad for the hinges, m for the slide and the kettle position).
// Chosen so that 0.3 needs most of the motion: knobs 0 -> -0.9 of a [-1.05, 0] range
// (complete past -0.6), light switch 0 -> -0.7 of [-0.75, 0] (past -0.4), slide cabinet
// 0 -> 0.45 m of [0, 0.5] (past 0.15 m), microwave 0 -> -1.0 of [-1.6, 0] (past -0.7), the
// kettle 0.6 m from its start to upright on the top burner (within 0.3 of it, upright).
const std::array<double, kObjectDim>& goal_values();
// The target elements of a task ("kitchen" or "kitchen_mixed").
std::array<int, 4> targets_of(const std::string& task);
// The L2 distance of element e's slice of `objects` (kObjectDim values) to its goal.
double distance_to_goal(int e, const double* objects);
}  // namespace kitchen

class KitchenEnv final : public Env {
 public:
  // task: "kitchen" or "kitchen_mixed" (the targets); std::invalid_argument otherwise.
  explicit KitchenEnv(const std::string& task = "kitchen", const EnvOptions& options = {});
  const std::string& name() const override { return name_; }
  int obs_dim() const override { return kitchen::kObsDim; }
  int action_dim() const override { return kitchen::kActionDim; }
  int max_episode_steps() const override { return max_steps_; }
  // DPPO's criterion (best chunk reward / act_steps >= threshold) cannot express "all four
  // subtasks": a chunk's reward counts the subtasks it completed. So success is
  // StepInfo::success (all four targets complete, success_criterion), and the return is the
  // number of subtasks completed. The threshold is used only when a config asks for DPPO's
  // criterion explicitly: 0.25 with act_steps 4 = "a chunk completed at least one subtask".
  double best_reward_threshold_for_success() const override { return 0.25; }
  SuccessCriterion success_criterion() const override { return SuccessCriterion::kStepSuccess; }
  // Fixed simulator state; the seed only drives the observation noise.
  std::vector<float> reset(uint64_t seed) override;
  // If the simulation diverges within the step (a policy can wedge the kettle until MuJoCo
  // reports a bad acceleration), the episode terminates there: reward 0,
  // StepInfo::diverged, and the state (and observation) from before the step, so a
  // fine-tuning run survives its policy's worst actions. Avoid and Lift throw instead.
  StepResult step(const float* action, std::size_t action_size) override;
  std::vector<float> observation() const override;
  bool done() const override { return done_; }
  // The state: mjData (state_io.h MjState; the servo targets are its ctrl), the noise seed,
  // the step counter, the completed elements and their order, started/done, episode length.
  std::vector<uint8_t> save_state() const override;
  void restore_state(const uint8_t* data, std::size_t size) override;
  using Env::restore_state;

  // For tests, demonstrators and statistics.
  const std::array<int, 4>& targets() const { return targets_; }
  bool is_target(int e) const;
  // Elements whose subtask has completed at some step of this episode (targets or not),
  // in the order they completed (several in one step: by element index).
  const std::vector<int>& completion_order() const { return order_; }
  bool completed(int e) const { return (completed_mask_ >> e) & 1u; }
  int targets_completed() const;
  // The noise-free joint values of the object block (kObjectDim) and the eef position.
  std::array<double, kitchen::kObjectDim> objects() const;
  std::array<double, 3> eef() const;
  // Sets element e's joint values (its slice, at rest) and re-evaluates nothing: the next
  // step's completion check sees them (tests). Keeps the episode running.
  void set_element(int e, const std::vector<double>& values);
  const mjModel* model() const { return model_.get(); }
  const mjData* data() const { return data_.get(); }

 private:
  void update_completion(int* newly_completed_targets);
  std::string name_;
  ModelPtr model_;
  DataPtr data_;
  int max_steps_;
  std::array<int, 4> targets_{};
  int gripper_body_, gripper_qpos_, gripper_dof_, finger_l_qpos_, finger_r_qpos_;
  std::array<int, kitchen::kNumElements> elem_qpos_{}, elem_dof_{};
  std::array<double, 3> gripper_origin_{};  // the gripper body's position at zero joint values
  uint64_t noise_seed_ = 0;
  int elapsed_ = 0;
  uint32_t completed_mask_ = 0;
  std::vector<int> order_;
  bool started_ = false, done_ = false;
  // The physics state before the current step, restored if the step diverges (sized once).
  std::vector<double> pre_qpos_, pre_qvel_, pre_act_, pre_ctrl_;
};

}  // namespace dia::models
