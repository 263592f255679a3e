// dia — command-line front end of the trainer.
#include <cstdio>
#include <exception>
#include <string>

#include "dia.h"
#include "trainer/cli/commands.h"

int main(int argc, char** argv) {
  CLI::App app{"dia: diffusion policies for robot control, fine-tuned with DIA"};
  app.require_subcommand(1);
  // The library's own string (dia.h's DIA_VERSION_*, the build's one home for the version),
  // so the program and libdia.so cannot disagree.
  app.set_version_flag("--version", std::string("dia ") + dia_version_string(),
                       "Print the version (libdia's) and exit");
  dia::cli::add_demo_command(app);
  dia::cli::add_pretrain_command(app);
  dia::cli::add_demos_command(app);
  dia::cli::add_plot_paths_command(app);
  dia::cli::add_plot_flow_command(app);
  dia::cli::add_finetune_command(app);
  dia::cli::add_eval_command(app);
  dia::cli::add_convert_command(app);
  dia::cli::add_probe_command(app);
  dia::cli::add_import_d3il_command(app);
  dia::cli::add_import_dppo_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dia: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
