// Placeholder registration until this subcommand's issue lands: it is listed in --help
// and fails with a clear message rather than being absent.
#include <stdexcept>

#include "trainer/cli/commands.h"

namespace dia::cli {

void add_pretrain_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("pretrain", "(not built yet)");
  cmd->callback([] { throw std::runtime_error("'dia pretrain' is not implemented yet"); });
}

}  // namespace dia::cli
