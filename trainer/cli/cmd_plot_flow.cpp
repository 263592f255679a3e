// `dia plot-flow`: the ordered subtask-completion flow on Kitchen (the paper's figure
// "Ordered subtask-completion flow"), as a stacked bar per position in the order: bar k
// splits the episodes by the subtask they completed k-th (grey: fewer than k subtasks).
// From a dataset (each demonstration's actions replayed in the env: the reset is fixed, so
// the replay is the recorded episode, and the completions are the env's own) or from
// rollouts of a checkpoint (`dia eval`'s evaluation, trainer/finetune/evaluate.h: chunks of
// act_steps, the current observation, one episode per env). Prints the flow, the most frequent orders,
// the mean number of target subtasks completed and the full-task success rate.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "models/kitchen/kitchen_env.h"
#include "runtime/checkpoint/checkpoint.h"
#include "trainer/cli/commands.h"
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

struct Episode {
  std::vector<int> order;  // elements in completion order
  int targets = 0;         // target subtasks completed
};

std::vector<Episode> from_dataset(const std::string& path, std::string* task) {
  const data::DemoSet set = data::read_robomimic_hdf5(path, {"state"});
  *task = set.env_name;
  if (*task != "kitchen" && *task != "kitchen_mixed")
    throw std::runtime_error(path + ": env '" + *task +
                             "' is not a Kitchen task (kitchen, kitchen_mixed)");
  if (set.action_dim != kt::kActionDim)
    throw std::runtime_error(path + ": action width " + std::to_string(set.action_dim) +
                             ", Kitchen has 4");
  std::vector<Episode> out;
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
std::vector<Episode> from_checkpoint(const FlowArgs& a) {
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
  const finetune::EvalResult r = finetune::evaluate_policy(m, o);
  std::vector<Episode> out;
  for (int e = 0; e < r.episodes; ++e)
    out.push_back({r.completion_orders[static_cast<size_t>(e)], static_cast<int>(std::lround(r.returns[static_cast<size_t>(e)]))});
  return out;
}

void check_out(const std::string& out) {
  if (out.find('\'') != std::string::npos)
    throw std::invalid_argument("--out must not contain a quote");
  const std::filesystem::path parent = std::filesystem::path(out).parent_path();
  const std::string dir = parent.empty() ? "." : parent.string();
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec) || ::access(dir.c_str(), W_OK) != 0)
    throw std::runtime_error("cannot write " + out + ": the directory " + dir +
                             " does not exist or is not writable");
}

void plot_flow(const std::vector<Episode>& eps, const std::string& task, const std::string& out,
               const std::string& title) {
  models::KitchenEnv probe(task);
  std::size_t positions = 4;
  for (const auto& e : eps) positions = std::max(positions, e.order.size());
  // count[k][el]: episodes whose k-th completed subtask is el; el = kNumElements: none.
  std::vector<std::vector<int>> count(positions, std::vector<int>(kt::kNumElements + 1, 0));
  std::map<std::string, int> orders;
  double targets = 0;
  int full = 0;
  for (const auto& e : eps) {
    std::string key;
    for (std::size_t k = 0; k < positions; ++k) {
      const int el = k < e.order.size() ? e.order[k] : kt::kNumElements;
      ++count[k][static_cast<std::size_t>(el)];
      if (k < e.order.size())
        key += (k ? "-" : "") + kt::element_labels()[static_cast<std::size_t>(el)];
    }
    ++orders[key.empty() ? "none" : key];
    targets += e.targets;
    full += e.targets == 4;
  }
  const double n = static_cast<double>(eps.size());
  const std::string dat = out + ".flow.dat", gp = out + ".flow.gp";
  {
    std::ofstream f(dat);
    for (std::size_t k = 0; k < positions; ++k) {
      f << (k + 1);
      for (int c : count[k]) f << ' ' << c / n;
      f << '\n';
    }
  }
  {
    static const char* colours[kt::kNumElements + 1] = {"#e6550d", "#fdae6b", "#31a354", "#3182bd",
                                                        "#756bb1", "#de2d26", "#d9d9d9"};
    std::ofstream f(gp);
    std::string t = title;
    t.erase(std::remove_if(t.begin(), t.end(), [](char c) { return c == '"' || c == '\\'; }),
            t.end());
    char sub[160];
    std::snprintf(sub, sizeof sub, "%d episodes, %.2f target subtasks, %.0f%% all four",
                  static_cast<int>(eps.size()), targets / n, 100.0 * full / n);
    f << "set terminal pngcairo size 900,600 noenhanced\nset output '" << out << "'\n"
      << "set title \"" << t << "\\n"
      << sub << "\"\n"
      << "set style data histograms\nset style histogram rowstacked\nset style fill solid 0.9 "
         "border -1\n"
      << "set boxwidth 0.7\nset yrange [0:1]\nset ylabel 'fraction of episodes'\n"
      << "set xlabel 'position in the completion order'\nset key outside right\n"
      << "plot ";
    for (int el = 0; el <= kt::kNumElements; ++el) {
      const std::string name = el == kt::kNumElements
                                   ? std::string("(none)")
                                   : kt::element_names()[static_cast<std::size_t>(el)] +
                                         (probe.is_target(el) ? " *" : "");
      f << (el ? ", '' " : "'" + dat + "' ") << "using " << (el + 2) << (el ? "" : ":xtic(1)")
        << " title '" << name << "' lc rgb '" << colours[el] << "'";
    }
    f << '\n';
  }
  const int rc = std::system(("gnuplot '" + gp + "'").c_str());
  std::remove(dat.c_str());
  std::remove(gp.c_str());
  if (rc != 0)
    throw std::runtime_error("gnuplot failed (exit " + std::to_string(rc) +
                             "); is gnuplot-nox installed?");
  std::printf("dia plot-flow: %s, %zu episodes -> %s\n", task.c_str(), eps.size(), out.c_str());
  std::printf("  target subtasks completed: %.3f per episode; all four: %d (%.1f%%)\n", targets / n,
              full, 100.0 * full / n);
  for (std::size_t k = 0; k < positions; ++k) {
    std::printf("  position %zu:", k + 1);
    for (int el = 0; el <= kt::kNumElements; ++el)
      if (count[k][static_cast<std::size_t>(el)])
        std::printf(" %s %d,",
                    el == kt::kNumElements
                        ? "none"
                        : kt::element_labels()[static_cast<std::size_t>(el)].c_str(),
                    count[k][static_cast<std::size_t>(el)]);
    std::printf("\n");
  }
  std::vector<std::pair<int, std::string>> by_count;
  for (auto& [o, c] : orders) by_count.push_back({-c, o});
  std::sort(by_count.begin(), by_count.end());
  std::printf("  %zu distinct orders; the most frequent:\n", orders.size());
  for (std::size_t i = 0; i < by_count.size() && i < 10; ++i)
    std::printf("    %4d  %s\n", -by_count[i].first, by_count[i].second.c_str());
}

void run_flow(const FlowArgs& a) {
  if (a.dataset.empty() == a.checkpoint.empty())
    throw std::invalid_argument("give exactly one of --dataset FILE or --checkpoint FILE");
  check_out(a.out);
  std::string task = a.task;
  std::vector<Episode> eps;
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
  plot_flow(eps, task, a.out, a.title.empty() ? source : a.title);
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
      ->check(CLI::PositiveNumber);
  cmd->add_option("--seed", a->seed, "rollout seed (sampler noise and observation noise)");
  cmd->add_flag("--deterministic", a->deterministic,
                "evaluation sampling (default: exploring, as fine-tuning)");
  cmd->add_option("--title", a->title, "plot title (default: the source file)");
  cmd->callback([a] { run_flow(*a); });
}

}  // namespace dia::cli
