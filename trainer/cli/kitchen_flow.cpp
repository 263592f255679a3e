// The Kitchen subtask-completion flow plot (kitchen_flow.h).
#include "trainer/cli/kitchen_flow.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "models/kitchen/kitchen_env.h"

namespace dia::cli {

namespace kt = models::kitchen;

std::vector<FlowEpisode> flow_episodes(const finetune::EvalResult& r) {
  if (r.completion_orders.size() != static_cast<std::size_t>(r.episodes))
    throw std::logic_error("flow_episodes: the evaluation did not record completions");
  std::vector<FlowEpisode> out;
  for (int e = 0; e < r.episodes; ++e)
    out.push_back({r.completion_orders[static_cast<size_t>(e)],
                   static_cast<int>(std::lround(r.returns[static_cast<size_t>(e)]))});
  return out;
}

void plot_kitchen_flow(const std::vector<FlowEpisode>& eps, const std::string& task, const std::string& out,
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
  std::printf("subtask-completion flow: %s, %zu episodes -> %s\n", task.c_str(), eps.size(), out.c_str());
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

}  // namespace dia::cli
