// Demonstrators for Kitchen on the arm (models/README.md "Kitchen on the arm",
// demonstrators): a subtask is a list of TCP waypoints (hand pointing down, fingers closed
// for pushing); each step the driver moves the TCP's set-point towards the next waypoint by
// at most a step length, solves damped-least-squares IK (models/arms/dls_ik.h) for it from
// the arm's actual joints, and emits the D4RL joint-velocity action that takes the observed
// joints there in one 80 ms step, clipped to [-1, 1]: the action recorded is the action
// applied. Implemented so far: the two burners' knobs, the light switch, the slide
// cabinet, the kettle and the microwave; the hinge cabinet throws std::invalid_argument.
#pragma once

#include <array>
#include <vector>

#include "models/demos.h"
#include "models/kitchen/kitchen_arm_env.h"

namespace dia::models::kitchen_arm {

struct Waypoint {
  std::array<double, 3> p;  // TCP position (world, m)
  int hold = 0;             // steps to stay once reached
  bool open = false;        // fingers open (grasping) or closed (pushing)
  bool turned = false;      // the hand turned 90 degrees about z (fingers close along world x)
};

// The waypoints of element e's subtask (kBottomBurner, kTopBurner, kLightSwitch,
// kSlideCabinet, kKettle, kMicrowave), from the scene's state in `env`.
std::vector<Waypoint> subtask_waypoints(const KitchenArmEnv& env, int e);

class ArmDriver {
 public:
  explicit ArmDriver(const KitchenArmEnv& env);
  // The action towards `target` (TCP set-point moved by at most `max_step` m), hand down,
  // fingers open (+1) or closed (-1), from the observation `obs` the env will step from.
  std::vector<float> action_towards(const KitchenArmEnv& env, const std::vector<float>& obs,
                                    const std::array<double, 3>& target, double max_step, bool open,
                                    bool turned = false);
  // The TCP's distance to `target` (m).
  double distance(const KitchenArmEnv& env, const std::array<double, 3>& target) const;

 private:
  panda::PandaArm arm_;
  DataPtr scratch_;
};

// One episode of `task` (reset with `seed`) working through `plan` in order at up to
// `max_step` m per step; a waypoint is reached within 1 cm, or left when 3 steps brought the
// TCP less than 3 mm closer, or after 40 steps. Stops 3
// steps after the last subtask's waypoints, when the env ends the episode, or at max_steps.
Demo make_arm_demo(const std::string& task, const std::vector<int>& plan, uint64_t seed,
                   double max_step = 0.03, int max_steps = 280);

}  // namespace dia::models::kitchen_arm
