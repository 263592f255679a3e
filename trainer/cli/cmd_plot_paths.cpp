// `dia plot-paths`: end-effector paths over the Avoid arena (TASKS.md "Plots"), drawn by
// gnuplot (pngcairo) from a data file, either from a dataset's demonstrations or from
// rollouts of a checkpoint in the Avoid env (the evaluation loop of `dia eval`).
// Paths are coloured by the mode they latched in row 3 (5..8), the route that matters for
// the fine-tuning reward, or (--color-by time) along the episode, as the paper's figure.
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "models/avoid/avoid_env.h"
#include "models/env.h"
#include "runtime/checkpoint/checkpoint.h"
#include "trainer/cli/avoid_plot.h"
#include "trainer/cli/commands.h"
#include "trainer/cli/output_path.h"
#include "trainer/cli/numeric_options.h"
#include "trainer/dataset/robomimic_hdf5.h"
#include "trainer/finetune/evaluate.h"

namespace dia::cli {
namespace {

struct PlotArgs {
  std::string dataset, checkpoint, out, title;
  std::string obs_key = "state";
  int episodes = 50;
  int max_paths = 0;  // 0 = all
  unsigned long long seed = 0;
  bool deterministic = false;
  int threads = 2;
  std::string color_by = "mode";
};

// Row 3's mode as the env latches it: x at the first point within +-0.03 of y = 0.26.
int row3_mode(const EefPath& p) {
  for (const auto& q : p.xy) {
    if (std::abs(q[1] - models::avoid::kRowY[2]) <= models::avoid::kRowWindow) {
      return models::avoid::mode_of(2, q[0]);
    }
  }
  return -1;
}

std::vector<EefPath> paths_from_dataset(const PlotArgs& a) {
  const data::DemoSet set = data::read_robomimic_hdf5(a.dataset, {a.obs_key});
  std::vector<EefPath> out;
  for (const auto& ep : set.episodes) {
    const int w = ep.obs_width.at(a.obs_key);
    if (w != models::avoid::kObsDim) {
      throw std::runtime_error(a.dataset + ": obs key '" + a.obs_key + "' has width " +
                               std::to_string(w) + "; an Avoid dataset has 4 (desired x, y, actual x, y)");
    }
    const auto& o = ep.obs.at(a.obs_key);
    EefPath p;
    for (int t = 0; t < ep.num_samples; ++t) p.xy.push_back({o[t * w + 2], o[t * w + 3]});
    out.push_back(std::move(p));
  }
  return out;
}

// One Avoid episode per env: DPPO's evaluation loop (chunks of act_steps, observation
// history of cond_steps padded with the first observation).
// Rollouts of a checkpoint through the same evaluation loop as `dia eval`
// (finetune::evaluate_policy), so the two commands draw the same episodes.
std::vector<EefPath> paths_from_checkpoint(const PlotArgs& a) {
  PolicyModel model;
  std::string err;
  if (!checkpoint::read_file(a.checkpoint, &model, &err)) throw std::runtime_error(err);
  finetune::EvalOptions o;
  o.task = "avoid";
  o.episodes = a.episodes;
  o.n_envs = a.episodes;
  o.n_threads = a.threads;
  o.deterministic = a.deterministic;
  o.seed = a.seed;
  o.record_paths = true;
  const finetune::EvalResult r = finetune::evaluate_policy(model, o);
  std::vector<EefPath> paths(r.paths.size());
  for (std::size_t e = 0; e < r.paths.size(); ++e) {
    paths[e].xy.push_back({models::avoid::kStartX, models::avoid::kStartY});  // the reset position
    for (std::size_t i = 0; i + 1 < r.paths[e].size(); i += 2) paths[e].xy.push_back({r.paths[e][i], r.paths[e][i + 1]});
    paths[e].collided = r.collided[e] != 0;
  }
  return paths;
}

}  // namespace

PathColour parse_path_colour(const std::string& name) {
  if (name == "mode") return PathColour::kMode;
  if (name == "time") return PathColour::kTime;
  throw std::invalid_argument("--color-by must be mode or time, not '" + name + "'");
}

void plot_avoid_paths(const std::vector<EefPath>& all, const std::string& out, const std::string& title_in,
                      int max_paths, PathColour colour) {
  if (out.find('\'') != std::string::npos) throw std::invalid_argument("--out must not contain a quote");
  std::vector<EefPath> paths = all;
  if (max_paths > 0 && static_cast<int>(paths.size()) > max_paths) paths.resize(max_paths);
  // Group by row-3 mode (-1: never reached row 3); collided paths get their own group.
  std::map<int, std::vector<const EefPath*>> groups;
  int collided = 0, reached = 0;
  for (const auto& p : paths) {
    const int g = p.collided ? 100 : row3_mode(p);
    groups[g].push_back(&p);
    collided += p.collided;
    for (const auto& q : p.xy) {
      if (q[1] > models::avoid::kGoalY) {
        ++reached;
        break;
      }
    }
  }
  char dat[] = "/tmp/dia_paths_XXXXXX";
  const int fd = mkstemp(dat);
  if (fd < 0) throw std::runtime_error("cannot create a temporary data file");
  close(fd);
  const std::string gp = std::string(dat) + ".gp";
  {
    std::ofstream f(dat);
    // gnuplot: data sets separated by two blank lines (plot ... index k), paths within a
    // set by one blank line (separate line segments).
    for (auto& [g, ps] : groups) {
      for (const EefPath* p : ps) {
        // Third column: the step's position along the episode in [0, 1] (--color-by time).
        const double last = p->xy.size() > 1 ? static_cast<double>(p->xy.size() - 1) : 1.0;
        for (std::size_t i = 0; i < p->xy.size(); ++i)
          f << p->xy[i][0] << ' ' << p->xy[i][1] << ' ' << static_cast<double>(i) / last << '\n';
        f << '\n';
      }
      f << "\n";
    }
  }
  const std::map<int, std::pair<const char*, const char*>> style = {
      {-1, {"#999999", "no row 3"}}, {5, {"#1f77b4", "mode 5"}}, {6, {"#ff7f0e", "mode 6"}},
      {7, {"#2ca02c", "mode 7"}},   {8, {"#9467bd", "mode 8"}}, {100, {"#d62728", "collided"}}};
  {
    std::ofstream f(gp);
    f << "set terminal pngcairo size 700,900 enhanced font 'Sans,11'\n"
      << "set output '" << out << "'\n"
      << "set size ratio -1\nset xrange [0.2:0.8]\nset yrange [-0.3:0.5]\n"
      << "set xlabel 'x (m)'\nset ylabel 'y (m)'\nset grid lc rgb '#dddddd'\n"
      << "set key outside bottom center horizontal\n";
    std::string title = title_in;
    // A double-quoted gnuplot string (so \n breaks the line); drop characters that
    // would end it or act as enhanced-text markup.
    for (char& ch : title) {
      if (ch == '"' || ch == '\\' || ch == '_' || ch == '^' || ch == '@' || ch == '{' || ch == '}') ch = ' ';
    }
    f << "set title \"" << title << "\\n" << paths.size() << " paths, " << reached
      << " past y = 0.4, " << collided << " collided\"\n";
    int obj = 1;
    for (const auto& o : models::avoid::kObstacles) {
      f << "set object " << obj++ << " circle at " << o.x << "," << o.y << " size " << o.r
        << " fc rgb '#555555' fs solid 0.9 border lc rgb '#222222' front\n";
    }
    f << "set label 2 'start' at 0.535,-0.285 front\n";
    int idx = 0;
    if (colour == PathColour::kTime) {
      // One palette for every group: dark at the start of the episode, yellow at its end.
      f << "set palette defined (0 '#440154', 0.33 '#31688e', 0.66 '#35b779', 1 '#fde725')\n"
        << "set cbrange [0:1]\nset cblabel 'fraction of the episode'\n"
        << "plot '" << dat << "' using 1:2:3 with lines lw 1.0 lc palette notitle";
      idx = 1;
    } else {
      f << "plot ";
    }
    for (auto& [g, ps] : groups) {
      if (colour == PathColour::kTime) break;
      const auto& st = style.at(g);
      f << (idx ? ", " : "") << "'" << dat << "' index " << idx << " with lines lw 1.2 lc rgb '"
        << st.first << "' title '" << st.second << " (" << ps.size() << ")'";
      ++idx;
    }
    // The goal line as a plotted function, so the key names it.
    f << ", 0.4 with lines dt 2 lw 2 lc rgb 'black' title 'goal y = 0.4'";
    f << ", '-' with points pt 7 ps 1.2 lc rgb 'black' notitle\n"
      << models::avoid::kStartX << ' ' << models::avoid::kStartY << "\ne\n";
  }
  const std::string cmd = "gnuplot '" + gp + "'";
  const int rc = std::system(cmd.c_str());
  std::remove(dat);
  std::remove(gp.c_str());
  if (rc != 0) throw std::runtime_error("gnuplot failed (exit " + std::to_string(rc) + "); is gnuplot-nox installed?");
  std::printf("dia plot-paths: %zu paths (%d past y = 0.4, %d collided) -> %s\n", paths.size(),
              reached, collided, out.c_str());
  for (auto& [g, ps] : groups) std::printf("  %-10s %zu\n", style.at(g).second, ps.size());
}

namespace {

void run_plot(const PlotArgs& a) {
  if (a.dataset.empty() == a.checkpoint.empty()) {
    throw std::invalid_argument("give exactly one of --dataset FILE or --checkpoint FILE");
  }
  prepare_plot_file("--out", a.out);  // before the rollouts (output_path.h)
  if (!a.dataset.empty()) {
    plot_avoid_paths(paths_from_dataset(a), a.out, a.title.empty() ? a.dataset : a.title, a.max_paths,
                     parse_path_colour(a.color_by));
  } else {
    if (a.episodes < 1) throw std::invalid_argument("--episodes must be >= 1");
    const std::string source = a.checkpoint + (a.deterministic ? " (deterministic)" : " (exploring)");
    plot_avoid_paths(paths_from_checkpoint(a), a.out, a.title.empty() ? source : a.title, a.max_paths,
                     parse_path_colour(a.color_by));
  }
}

}  // namespace

void add_plot_paths_command(CLI::App& app) {
  auto args = std::make_shared<PlotArgs>();
  auto* cmd = app.add_subcommand("plot-paths", "Draw Avoid end-effector paths to a PNG (gnuplot)");
  cmd->add_option("--dataset", args->dataset, "robomimic HDF5 dataset of Avoid demonstrations");
  cmd->add_option("--checkpoint", args->checkpoint, ".dia policy to roll out in Avoid");
  cmd->add_option("--out", args->out, "output .png")->required();
  cmd->add_option("--obs-key", args->obs_key, "dataset obs key holding the 4-D observation (default state)");
  cmd->add_option("--episodes", args->episodes, "checkpoint rollouts (one episode per env, default 50)")
      ->check(positive_int());
  cmd->add_option("--seed", args->seed, "rollout seed (sampler noise and env seeds)")->check(seed_value());
  cmd->add_flag("--deterministic", args->deterministic, "evaluation sampling (default: exploring, as fine-tuning)");
  cmd->add_option("--threads", args->threads, "threads stepping the envs (default 2)")->check(positive_int());
  cmd->add_option("--max-paths", args->max_paths, "draw at most this many paths (0 = all)")
      ->check(non_negative_int());
  cmd->add_option("--title", args->title, "plot title (default: the source file)");
  cmd->add_option("--color-by", args->color_by, "mode (row-3 mode, default) or time (along the episode)")
      ->check(CLI::IsMember({"mode", "time"}));
  cmd->callback([args] { run_plot(*args); });
}

}  // namespace dia::cli
