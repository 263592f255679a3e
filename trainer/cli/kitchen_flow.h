// The ordered subtask-completion flow on Kitchen (the paper's figure "Ordered
// subtask-completion flow"), as a stacked bar per position in the order: bar k splits the
// episodes by the subtask they completed k-th (grey: fewer than k subtasks), drawn by
// gnuplot. One plotter for `dia plot-flow` (datasets, checkpoints) and `dia eval --flow-png`.
#pragma once

#include <string>
#include <vector>

#include "trainer/finetune/evaluate.h"

namespace dia::cli {

struct FlowEpisode {
  std::vector<int> order;  // elements in completion order (models/kitchen/kitchen_env.h)
  int targets = 0;         // target subtasks completed
};

// An evaluation's episodes (EvalOptions::record_completions); a Kitchen episode's return is
// the number of target subtasks it completed (the reward counts each newly completed target
// once). Throws std::logic_error if completions were not recorded.
std::vector<FlowEpisode> flow_episodes(const finetune::EvalResult& r);

// Draws the flow of `eps` on `task` (kitchen or kitchen_mixed: which elements are targets)
// and prints the counts, the most frequent orders, the mean target subtasks and the
// full-task rate. Throws std::runtime_error when gnuplot fails.
void plot_kitchen_flow(const std::vector<FlowEpisode>& eps, const std::string& task, const std::string& png,
                       const std::string& title);

}  // namespace dia::cli
