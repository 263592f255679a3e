// `dia demos`: scripted demonstrations of a task (models/) written as a robomimic HDF5
// dataset (trainer/dataset/). The observation goes to one obs key, "state", holding the
// task's whole observation vector in the env's order, so the order of columns can never
// depend on how keys sort.
#include <algorithm>
#include <array>
#include <cstdio>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "models/avoid/avoid_demos.h"
#include "models/avoid/avoid_env.h"
#include "models/kitchen/kitchen_demos.h"
#include "models/kitchen/kitchen_env.h"
#include "models/lift/lift_demos.h"
#include "trainer/cli/commands.h"
#include "trainer/cli/output_path.h"
#include "trainer/cli/numeric_options.h"
#include "trainer/dataset/from_demos.h"
#include "trainer/dataset/robomimic_hdf5.h"

namespace dia::cli {
namespace {

struct DemosArgs {
  std::string task;
  std::string variant;
  std::string out;
  int episodes = -1;  // unset = the task's default; an explicit value must be >= 1
  unsigned long long seed = 0;
};

// Kitchen: how many target subtasks each demonstration solves (success = all four), how
// many subtasks in all, how often each subtask occurs, and the completion orders.
void print_kitchen_summary(const std::vector<models::Demo>& demos) {
  std::map<int, int> by_targets, by_subtasks;
  std::map<std::string, int> orders;
  std::array<int, models::kitchen::kNumElements> per_element{};
  for (const auto& d : demos) {
    by_targets[d.targets_completed]++;
    by_subtasks[static_cast<int>(d.subtasks.size())]++;
    orders[d.label]++;
    for (int e : d.subtasks) per_element[static_cast<std::size_t>(e)]++;
  }
  std::printf("  target subtasks completed per demo:");
  for (auto& [k, n] : by_targets) std::printf(" %d: %d,", k, n);
  std::printf("\n  subtasks completed per demo:");
  for (auto& [k, n] : by_subtasks) std::printf(" %d: %d,", k, n);
  std::printf("\n  demos per subtask:");
  for (int e = 0; e < models::kitchen::kNumElements; ++e)
    std::printf(" %s %d,", models::kitchen::element_labels()[static_cast<std::size_t>(e)].c_str(),
                per_element[static_cast<std::size_t>(e)]);
  std::vector<std::pair<int, std::string>> by_count;
  for (auto& [o, n] : orders) by_count.push_back({-n, o});
  std::sort(by_count.begin(), by_count.end());
  std::printf("\n  %zu distinct completion orders; the most frequent:\n", orders.size());
  for (std::size_t i = 0; i < by_count.size() && i < 10; ++i)
    std::printf("    %4d  %s\n", -by_count[i].first, by_count[i].second.c_str());
}

void print_summary(const std::string& task, const std::vector<models::Demo>& demos,
                   const std::string& out) {
  std::vector<int> lengths;
  std::map<std::string, int> labels;
  std::map<std::string, std::vector<int>> label_lengths;
  int successes = 0;
  long long steps = 0;
  for (const auto& d : demos) {
    lengths.push_back(d.num_steps);
    labels[d.label]++;
    label_lengths[d.label].push_back(d.num_steps);
    successes += d.success ? 1 : 0;
    steps += d.num_steps;
  }
  std::sort(lengths.begin(), lengths.end());
  std::printf("dia demos: %s -> %s\n", task.c_str(), out.c_str());
  std::printf("  episodes %zu, steps %lld, length min %d / median %d / max %d\n", demos.size(),
              steps, lengths.front(), lengths[lengths.size() / 2], lengths.back());
  std::printf("  success %d / %zu (%.1f%%)\n", successes, demos.size(),
              100.0 * successes / static_cast<double>(demos.size()));
  if (task.rfind("kitchen", 0) == 0) {
    print_kitchen_summary(demos);
    return;
  }
  std::printf("  %s:\n", task == "avoid" ? "routes (modes row 1-2-3)" : "profiles");
  for (auto& [label, n] : labels) {
    auto& l = label_lengths[label];
    std::sort(l.begin(), l.end());
    std::printf("    %-14s %4d episodes, median length %d\n", label.c_str(), n, l[l.size() / 2]);
  }
}

void run_demos(const DemosArgs& a) {
  if (a.episodes == 0) throw std::invalid_argument("--episodes must be >= 1");
  prepare_output_file("--out", a.out);  // before the demonstrators run (output_path.h)
  std::vector<models::Demo> demos;
  std::string env_args;
  if (a.task == "avoid") {
    if (a.variant.empty()) throw std::invalid_argument("--task avoid needs --variant m1|m2|m3");
    const auto v = models::avoid::variant_by_name(a.variant);
    const int n = a.episodes < 0 ? models::avoid::kDefaultEpisodes : a.episodes;
    demos = models::avoid::make_demos(a.variant, n, a.seed);
    env_args = "{\"env_name\": \"avoid\", \"variant\": \"" + v.name + "\", \"final_modes\": [" +
               std::to_string(v.final_modes[0]) + ", " + std::to_string(v.final_modes[1]) +
               "], \"obs_dim\": 4, \"action_dim\": 2, \"max_episode_steps\": 100, "
               "\"plant\": \"tracking\", \"timing\": \"d3il\", "
               "\"obs_keys\": [\"state\"], \"seed\": " + std::to_string(a.seed) + "}";
  } else if (a.task == "lift") {
    if (!a.variant.empty()) throw std::invalid_argument("--variant applies to --task avoid and kitchen only");
    const int n = a.episodes < 0 ? 300 : a.episodes;
    demos = models::lift::make_demos(n, a.seed);
    env_args = "{\"env_name\": \"lift\", \"obs_dim\": 19, \"action_dim\": 7, "
               "\"max_episode_steps\": 300, \"control_freq\": 20, \"obs_keys\": [\"state\"], "
               "\"seed\": " + std::to_string(a.seed) + "}";
  } else if (a.task == "kitchen") {
    if (a.variant.empty()) throw std::invalid_argument("--task kitchen needs --variant complete|partial|mixed");
    const auto& v = models::kitchen::variant_by_name(a.variant);
    const int n = a.episodes < 0 ? v.default_episodes : a.episodes;
    demos = models::kitchen::make_demos(v.name, n, a.seed);
    std::string targets;
    for (int e : models::kitchen::targets_of(v.task))
      targets += std::string(targets.empty() ? "" : ", ") + "\"" +
                 models::kitchen::element_names()[static_cast<std::size_t>(e)] + "\"";
    // The set is recorded in (and fine-tunes on) the env of its targets: kitchen_mixed for Mixed.
    // The demonstrators drive the floating gripper: "robot": "gripper" (models/README.md
    // "Kitchen on the arm").
    env_args = "{\"env_name\": \"" + v.task + "\", \"robot\": \"gripper\", \"variant\": \"" + v.name +
               "\", \"targets\": [" + targets +
               "], \"obs_dim\": " + std::to_string(models::kitchen::kObsDim) + ", \"action_dim\": " +
               std::to_string(models::kitchen::kActionDim) + ", \"max_episode_steps\": " +
               std::to_string(models::kitchen::kMaxEpisodeSteps) + ", \"control_freq\": 12.5, "
               "\"obs_keys\": [\"state\"], \"seed\": " + std::to_string(a.seed) + "}";
    data::write_robomimic_hdf5(a.out, data::demo_set_from(v.task, env_args, demos));
    print_summary(v.task, demos, a.out);
    return;
  } else {
    throw std::invalid_argument("unknown --task '" + a.task + "' (avoid, lift or kitchen)");
  }
  data::write_robomimic_hdf5(a.out, data::demo_set_from(a.task, env_args, demos));
  print_summary(a.task, demos, a.out);
}

}  // namespace

void add_demos_command(CLI::App& app) {
  auto args = std::make_shared<DemosArgs>();
  auto* cmd = app.add_subcommand("demos", "Generate scripted demonstrations as a robomimic HDF5 dataset");
  cmd->add_option("--task", args->task, "avoid, lift or kitchen")->required();
  cmd->add_option("--variant", args->variant,
                  "demonstration set: Avoid m1, m2 or m3; Kitchen complete, partial or mixed");
  cmd->add_option("--out", args->out, "output .hdf5 file")->required();
  // issue 12: --episodes 0 used to mean "the default" and wrote 100 episodes.
  cmd->add_option("--episodes", args->episodes,
                  "number of demonstrations, >= 1 (default: avoid " + std::to_string(models::avoid::kDefaultEpisodes) +
                      ", lift 300, kitchen complete 17, partial and mixed 551)")
      ->check(positive_int());
  cmd->add_option("--seed", args->seed, "seed of the demonstrators (default 0)")->check(seed_value());
  cmd->callback([args] { run_demos(*args); });
}

}  // namespace dia::cli
