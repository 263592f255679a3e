// `dia eval --checkpoint F --task T --episodes N [--deterministic]`: return, success rate
// and time to first success of a checkpoint (trainer/finetune/evaluate.h); --paths-png
// draws the Avoid end-effector paths; for Avoid it also counts the episodes per latched mode
// (row 1: which side of the first obstacle, as the paper's appendix counts per checkpoint);
// --flow-png draws the Kitchen subtask-completion flow of the same episodes.
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include "runtime/checkpoint/checkpoint.h"
#include "trainer/cli/avoid_plot.h"
#include "trainer/cli/commands.h"
#include "trainer/cli/output_path.h"
#include "trainer/cli/numeric_options.h"
#include "trainer/cli/kitchen_flow.h"
#include "trainer/finetune/evaluate.h"

namespace dia::cli {

void add_eval_command(CLI::App& app) {
  struct Args {
    std::string checkpoint, task = "avoid", paths_png, flow_png, json;
    std::string color_by = "mode";
    std::string plant = "tracking", timing = "d3il", collision_check = "step";
    std::string robot = "panda";
    int episodes = 50, threads = 2;
    unsigned long long seed = 0;
    bool deterministic = false;
    double success_threshold = -1;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("eval", "Evaluate a checkpoint: return, success rate, time to first success");
  cmd->add_option("--checkpoint", a->checkpoint, ".dia file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--task", a->task, "avoid, lift, kitchen or kitchen_mixed");
  cmd->add_option("--episodes", a->episodes, "episodes (default 50)")->check(positive_int());
  cmd->add_option("--seed", a->seed, "sampler and reset seed (default 0)")->check(seed_value());
  cmd->add_option("--threads", a->threads, "env threads (default 2)")->check(positive_int());
  cmd->add_flag("--deterministic", a->deterministic, "deterministic sampling (SPEC 3), else exploring");
  cmd->add_option("--paths-png", a->paths_png, "Avoid: draw the end-effector paths to this PNG");
  cmd->add_option("--color-by", a->color_by, "--paths-png colouring: mode (row-3 mode, default) or time")
      ->check(CLI::IsMember({"mode", "time"}));
  cmd->add_option("--flow-png", a->flow_png, "Kitchen: draw the subtask-completion flow to this PNG");
  cmd->add_option("--success-threshold", a->success_threshold,
                  "DPPO's criterion: success = best chunk reward / act_steps >= this (default: the "
                  "task's own; Avoid 2, Lift 1, Kitchen full-task success)")
      ->check(non_negative_number());
  cmd->add_option("--json", a->json, "also write the summary as JSON to this file");
  cmd->add_option("--plant", a->plant, "Avoid: tracking (D3IL's lag, default) or stiff")
      ->check(CLI::IsMember({"tracking", "stiff"}));
  cmd->add_option("--timing", a->timing, "Avoid: d3il (pre-step obs and reward, default) or post")
      ->check(CLI::IsMember({"d3il", "post"}));
  cmd->add_option("--collision-check", a->collision_check, "Avoid: step (default) or substep")
      ->check(CLI::IsMember({"step", "substep"}));
  cmd->add_option("--robot", a->robot, "Kitchen: panda (D4RL's arm, default) or gripper")
      ->check(CLI::IsMember({"panda", "gripper"}));
  cmd->callback([a] {
    const bool kitchen = a->task == "kitchen" || a->task == "kitchen_mixed";
    if (!a->flow_png.empty() && !kitchen)
      throw std::invalid_argument("--flow-png applies to --task kitchen or kitchen_mixed");
    if (!a->paths_png.empty() && a->task != "avoid")
      throw std::invalid_argument("--paths-png applies to --task avoid");
    // Every output path before the rollouts, not after them (output_path.h).
    if (!a->flow_png.empty()) prepare_plot_file("--flow-png", a->flow_png);
    if (!a->paths_png.empty()) prepare_plot_file("--paths-png", a->paths_png);
    if (!a->json.empty()) prepare_output_file("--json", a->json);
    PolicyModel m;
    std::string err;
    if (!checkpoint::read_file(a->checkpoint, &m, &err)) throw std::runtime_error(err);
    finetune::EvalOptions o;
    o.task = a->task;
    o.episodes = a->episodes;
    o.n_envs = std::min(a->episodes, 50);
    o.n_threads = a->threads;
    o.seed = a->seed;
    o.deterministic = a->deterministic;
    o.record_paths = !a->paths_png.empty();
    o.record_completions = !a->flow_png.empty();
    o.success_threshold = a->success_threshold;
    o.plant = a->plant;
    o.timing = a->timing;
    o.collision_check = a->collision_check;
    o.robot = a->robot;
    const auto r = finetune::evaluate_policy(m, o);
    std::printf("episodes %d | return %.3f +- %.3f | success rate %.3f | time to first success %s\n", r.episodes,
                r.mean_return, r.sd_return, r.success_rate,
                std::isnan(r.mean_time_to_first_success)
                    ? "n/a"
                    : (std::to_string(r.mean_time_to_first_success) + " env steps").c_str());
    // Avoid: which way the episodes went (the paper's appendix counts row 1: left/right).
    const auto counts = finetune::mode_counts(r);
    std::string modes_line, modes_json;
    for (int row = 0; row < 3; ++row) {
      std::string line, js;
      for (int k = 0; k < 9; ++k) {
        if (!counts[row][k]) continue;
        line += " mode " + std::to_string(k) + (row == 0 ? (k == 0 ? " (left)" : " (right)") : "") + ": " +
                std::to_string(counts[row][k]) + ",";
        js += std::string(js.empty() ? "" : ", ") + "\"" + std::to_string(k) + "\": " + std::to_string(counts[row][k]);
      }
      if (line.empty()) continue;
      line.pop_back();
      modes_line += std::string(modes_line.empty() ? "" : " |") + " row " + std::to_string(row + 1) + ":" + line;
      modes_json += std::string(modes_json.empty() ? "" : ", ") + "\"row" + std::to_string(row + 1) + "\": {" + js + "}";
    }
    if (!modes_line.empty()) std::printf("episodes per latched mode:%s\n", modes_line.c_str());
    if (!a->json.empty()) {
      FILE* f = std::fopen(a->json.c_str(), "w");
      if (!f) throw std::runtime_error("cannot write " + a->json);
      std::fprintf(f, "{\"episodes\": %d, \"mean_return\": %.9g, \"sd_return\": %.9g, \"success_rate\": %.9g, "
                      "\"mean_time_to_first_success\": %s, \"modes\": {%s}}\n",
                   r.episodes, r.mean_return, r.sd_return, r.success_rate,
                   std::isnan(r.mean_time_to_first_success) ? "null"
                                                            : std::to_string(r.mean_time_to_first_success).c_str(),
                   modes_json.c_str());
      std::fclose(f);
    }
    if (!a->paths_png.empty()) {
      std::vector<EefPath> paths(r.paths.size());
      for (size_t e = 0; e < r.paths.size(); ++e) {
        for (size_t i = 0; i + 1 < r.paths[e].size(); i += 2) paths[e].xy.push_back({r.paths[e][i], r.paths[e][i + 1]});
        paths[e].collided = r.collided[e] != 0;
      }
      plot_avoid_paths(paths, a->paths_png,
                       a->checkpoint + (a->deterministic ? " (deterministic)" : " (exploring)"), 0,
                       parse_path_colour(a->color_by));
    }
    if (!a->flow_png.empty())
      plot_kitchen_flow(flow_episodes(r), a->task, a->flow_png,
                        a->checkpoint + (a->deterministic ? " (deterministic)" : " (exploring)"));
  });
}

}  // namespace dia::cli
