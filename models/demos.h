// Scripted demonstrations in memory. models/ knows nothing of HDF5: `dia demos`
// (trainer/cli/cmd_demos.cpp) turns these into a dia::data::DemoSet and writes it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace dia::models {

struct Demo {
  int obs_dim = 0;
  int action_dim = 0;
  int num_steps = 0;
  std::vector<float> obs;      // num_steps x obs_dim: the observation each action saw
  std::vector<float> actions;  // num_steps x action_dim: the action actually commanded
  std::vector<float> rewards;  // num_steps: the env reward of each step
  bool success = false;        // the task's success condition held at some step
  std::string label;           // Avoid: route "1-2-5"; Lift: demonstrator profile name
  std::array<int8_t, 3> modes{{-1, -1, -1}};  // Avoid: latched modes per row
  int profile = -1;            // Lift: demonstrator profile index 0..5
  int attempts = 0;            // Avoid: samples drawn until one passed the checks
                               // Lift: grasp attempts in the episode
  uint64_t seed = 0;           // the episode's own seed (reproduces it alone)
  std::vector<int> subtasks;   // Kitchen: the elements whose subtask completed, in order

  // One demonstrator step: records the observation the action saw (obs_dim floats) and
  // the action (action_dim floats), steps env with it and records the reward. Returns the
  // env's StepResult.
  template <class EnvT>
  auto step_and_record(EnvT& env, const float* obs, const float* a) {
    this->obs.insert(this->obs.end(), obs, obs + obs_dim);
    actions.insert(actions.end(), a, a + action_dim);
    auto r = env.step(a, static_cast<std::size_t>(action_dim));
    rewards.push_back(static_cast<float>(r.reward));
    ++num_steps;
    return r;
  }
  int targets_completed = 0;   // Kitchen: how many of them are the task's targets
};

}  // namespace dia::models
