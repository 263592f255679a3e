// The scripted demonstrators' episodes (models/demos.h) as a robomimic DemoSet: one obs
// key "state" holding the whole observation vector (docs/DATASETS.md). The one place that
// maps a task's demonstrations onto the dataset layout; `dia demos` and the fine-tuning
// demo's bootstrap both write through it.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "models/demos.h"
#include "trainer/dataset/robomimic_hdf5.h"

namespace dia::data {

inline DemoSet demo_set_from(const std::string& task, const std::string& env_args,
                             const std::vector<models::Demo>& demos) {
  DemoSet set;
  set.env_name = task;
  set.env_args = env_args;
  set.action_dim = demos.empty() ? 0 : demos.front().action_dim;
  set.episodes.reserve(demos.size());
  for (const models::Demo& d : demos) {
    DemoEpisode ep;
    ep.num_samples = d.num_steps;
    ep.obs["state"] = d.obs;
    ep.obs_width["state"] = d.obs_dim;
    ep.actions = d.actions;
    ep.rewards = d.rewards;
    ep.dones.assign(static_cast<std::size_t>(d.num_steps), 0);
    if (d.num_steps > 0) ep.dones.back() = 1;  // robomimic: done on the last sample
    set.episodes.push_back(std::move(ep));
  }
  return set;
}

}  // namespace dia::data
