// `dia plot-flow`: the ordered subtask-completion flow on Kitchen (kitchen_flow.h).
// From a dataset (each demonstration's actions replayed in the env: the reset is fixed, so
// the replay is the recorded episode, and the completions are the env's own) or from
// rollouts of a checkpoint (`dia eval`'s evaluation, trainer/finetune/evaluate.h: chunks of
// act_steps, the current observation, one episode per env). Prints the flow, the most frequent orders,
// the mean number of target subtasks completed and the full-task success rate.
#include <algorithm>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "models/kitchen/kitchen_env.h"
#include "runtime/checkpoint/checkpoint.h"
#include "trainer/cli/commands.h"
#include "trainer/cli/output_path.h"
#include "trainer/cli/numeric_options.h"
#include "trainer/cli/kitchen_flow.h"
#include "trainer/dataset/robomimic_hdf5.h"
#include "trainer/finetune/evaluate.h"

namespace dia::cli {
namespace {

namespace kt = models::kitchen;

struct FlowArgs {
  std::string dataset, checkpoint, task = "kitchen", out, title;
  int episodes = 50;
  unsigned long long seed = 0;
  bool deterministic = false;
};

std::vector<FlowEpisode> from_dataset(const std::string& path, std::string* task) {
  const data::DemoSet set = data::read_robomimic_hdf5(path, {"state"});
  *task = set.env_name;
  if (*task != "kitchen" && *task != "kitchen_mixed")
    throw std::runtime_error(path + ": env '" + *task +
                             "' is not a Kitchen task (kitchen, kitchen_mixed)");
  if (set.action_dim != kt::kActionDim)
    throw std::runtime_error(path + ": action width " + std::to_string(set.action_dim) +
                             ", Kitchen has 4");
  std::vector<FlowEpisode> out;
  for (const auto& ep : set.episodes) {
    models::EnvOptions o;
    o.max_episode_steps = std::max(kt::kMaxEpisodeSteps, ep.num_samples);
    models::KitchenEnv env(*task, o);
    env.reset(0);  // the state is the same for every seed; only the noise differs
    for (int t = 0; t < ep.num_samples && !env.done(); ++t)
      env.step(ep.actions.data() + static_cast<std::size_t>(t) * kt::kActionDim, kt::kActionDim);
    out.push_back({env.completion_order(), env.targets_completed()});
  }
  return out;
}

// `dia eval`'s rollouts (trainer/finetune/evaluate.h), all episodes in one round, each
// episode's completion order recorded; a Kitchen episode's return is the number of target
// subtasks it completed (the reward counts each newly completed target once).
std::vector<FlowEpisode> from_checkpoint(const FlowArgs& a) {
  PolicyModel m;
  std::string err;
  if (!checkpoint::read_file(a.checkpoint, &m, &err)) throw std::runtime_error(err);
  if (m.dims.obs_dim != kt::kObsDim || m.dims.action_dim != kt::kActionDim)
    throw std::runtime_error(a.checkpoint + ": obs/action sizes " + std::to_string(m.dims.obs_dim) + "/" +
                             std::to_string(m.dims.action_dim) + " are not Kitchen's 29/4");
  finetune::EvalOptions o;
  o.task = a.task;
  o.episodes = a.episodes;
  o.n_envs = a.episodes;
  o.seed = a.seed;
  o.deterministic = a.deterministic;
  o.record_completions = true;
  o.robot = "gripper";  // the 29/4 Kitchen checked above (models/README.md "Kitchen on the arm")
  return flow_episodes(finetune::evaluate_policy(m, o));
}

void run_flow(const FlowArgs& a) {
  if (a.dataset.empty() == a.checkpoint.empty())
    throw std::invalid_argument("give exactly one of --dataset FILE or --checkpoint FILE");
  prepare_plot_file("--out", a.out);  // before the rollouts (output_path.h)
  std::string task = a.task;
  std::vector<FlowEpisode> eps;
  std::string source;
  if (!a.dataset.empty()) {
    eps = from_dataset(a.dataset, &task);
    source = a.dataset;
  } else {
    if (task != "kitchen" && task != "kitchen_mixed")
      throw std::invalid_argument("--task must be kitchen or kitchen_mixed, not '" + task + "'");
    eps = from_checkpoint(a);
    source = a.checkpoint + (a.deterministic ? " (deterministic)" : " (exploring)");
  }
  if (eps.empty()) throw std::runtime_error("plot-flow: no episodes");
  plot_kitchen_flow(eps, task, a.out, a.title.empty() ? source : a.title);
}

}  // namespace

void add_plot_flow_command(CLI::App& app) {
  auto a = std::make_shared<FlowArgs>();
  auto* cmd = app.add_subcommand("plot-flow",
                                 "Draw the Kitchen subtask-completion flow to a PNG (gnuplot)");
  cmd->add_option("--dataset", a->dataset,
                  "robomimic HDF5 of Kitchen demonstrations (dia demos --task kitchen)");
  cmd->add_option("--checkpoint", a->checkpoint, ".dia policy to roll out");
  cmd->add_option("--task", a->task, "with --checkpoint: kitchen (default) or kitchen_mixed");
  cmd->add_option("--out", a->out, "output .png")->required();
  cmd->add_option("--episodes", a->episodes, "checkpoint rollouts, one per env (default 50)")
      ->check(positive_int());
  cmd->add_option("--seed", a->seed, "rollout seed (sampler noise and observation noise)")->check(seed_value());
  cmd->add_flag("--deterministic", a->deterministic,
                "evaluation sampling (default: exploring, as fine-tuning)");
  cmd->add_option("--title", a->title, "plot title (default: the source file)");
  cmd->callback([a] { run_flow(*a); });
}

}  // namespace dia::cli
