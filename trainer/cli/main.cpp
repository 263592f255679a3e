// dia — command-line front end of the trainer.
#include <cstdio>
#include <exception>
#include <string>

#include "dia.h"
#include "trainer/cli/commands.h"
#include "trainer/cli/usage_errors.h"

namespace {

// A usage error in CLI11's form (the message, then the hint) and with its exit code.
int usage_error(const std::string& msg, int code) {
  std::fprintf(stderr, "dia: %s\nRun with --help for more information.\n", msg.c_str());
  return code;
}

int usage_error(const std::string& msg, CLI::ExitCodes code) { return usage_error(msg, static_cast<int>(code)); }

}  // namespace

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
  dia::cli::add_gradients_command(app);
  dia::cli::add_import_d3il_command(app);
  dia::cli::add_import_dppo_command(app);
  // CLI11 would say "A subcommand is required" for an unknown first word: name it instead.
  if (argc < 2) return usage_error(dia::cli::explain_missing_command(app), CLI::ExitCodes::RequiredError);
  const std::string bad_word = dia::cli::check_command_word(app, argc, argv);
  if (!bad_word.empty()) return usage_error(bad_word, CLI::ExitCodes::ExtrasError);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ExtrasError& e) {
    return usage_error(dia::cli::explain_extras(app, e), CLI::ExitCodes::ExtrasError);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    return usage_error(e.what(), e.get_exit_code());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dia: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
