// The Avoid arena plot (TASKS.md "Plots"): end-effector paths over x in [0.2, 0.8],
// y in [-0.3, 0.5], the obstacles and the y = 0.4 goal line, drawn by gnuplot. One plotter
// for `dia plot-paths` (datasets, checkpoint rollouts) and `dia eval --paths-png`.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace dia::cli {

struct EefPath {
  std::vector<std::array<float, 2>> xy;  // actual end-effector (x, y) per env step
  bool collided = false;
};

// How paths are coloured: by the mode they latch in row 3 (red when they collided), or by
// the time along the episode (a palette from the first to the last step, as the paper's
// path figure; collisions are then only counted in the title).
enum class PathColour { kMode, kTime };

// Draws the paths and prints a summary line. Throws std::runtime_error when gnuplot fails.
// max_paths > 0 draws at most that many.
void plot_avoid_paths(const std::vector<EefPath>& paths, const std::string& png, const std::string& title,
                      int max_paths = 0, PathColour colour = PathColour::kMode);

// "mode" or "time" (the CLI's --color-by); throws std::invalid_argument otherwise.
PathColour parse_path_colour(const std::string& name);

}  // namespace dia::cli
