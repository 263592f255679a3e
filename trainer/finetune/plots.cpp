// The learning-curve and critic-health PNGs of a run (gnuplot).
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "trainer/finetune/finetune.h"

namespace dia::finetune {

namespace {
// Writes a gnuplot script beside the PNG (png + ".gp", kept for re-plotting) and runs it.
bool run_gnuplot(const std::string& png, const std::string& script, std::string* error) {
  const std::string gp = png + ".gp";
  std::ofstream(gp) << script;
  const std::string cmd = "gnuplot '" + gp + "' 2>/dev/null";
  if (std::system(cmd.c_str()) != 0) {
    if (error) *error = "gnuplot failed on " + gp;
    return false;
  }
  return true;
}
}  // namespace

bool plot_learning_curve(const std::string& metrics_csv, const std::string& png,
                         const std::string& title, std::string* error) {
  std::ostringstream g;
  g << "set terminal pngcairo size 900,500\nset output '" << png << "'\n"
    << "set datafile separator ','\nset datafile missing 'NaN'\nset key autotitle columnhead bottom right\n"
    << "set title '" << title << "' noenhanced\nset xlabel 'iteration'\nset ylabel 'episode return'\n"
    << "set grid\nplot '" << metrics_csv << "' using 1:3 with linespoints title 'train (exploring)', "
    << "'' using 1:7 with points pt 7 title 'eval (deterministic)'\n";
  return run_gnuplot(png, g.str(), error);
}

bool plot_critic_health(const std::string& metrics_csv, const std::string& png, const std::string& title,
                        std::string* error) {
  // Columns by name (gnuplot 5 reads the CSV header), so a new metric column moves nothing.
  std::ostringstream g;
  g << "set terminal pngcairo size 900,700\nset output '" << png << "'\n"
    << "set datafile separator ','\nset datafile missing 'NaN'\nset key noenhanced bottom right\n"
    << "set multiplot layout 2,1 title '" << title << ": critic health (SPEC 6.1)' noenhanced\n"
    << "set grid\nset ylabel 'correlation / ratio'\nset yrange [-1:*]\n"
    << "plot '" << metrics_csv << "' using 1:'q_return_corr' with linespoints title 'corr(Qhat, R_t)', "
    << "'' using 1:'q_sd_ratio' with linespoints title 'sd(Qhat)/sd(R_t)', "
    << "'' using 1:'adv_in_out_corr' with linespoints title 'corr(sum A_in, A_out)'\n"
    << "set yrange [*:*]\nset xlabel 'iteration'\nset ylabel 'c_B'\n"
    << "plot '" << metrics_csv << "' using 1:'c_b' with linespoints title 'c_B = sd(A_out)/sd(A_in)'\n"
    << "unset multiplot\n";
  return run_gnuplot(png, g.str(), error);
}

}  // namespace dia::finetune
