// `dia convert --weights bf16|fp32 IN OUT`: the checkpoint's actor weights as bf16 (issue 13
// item 3: rounded to the nearest bf16, schema version 3) or back to float32 (exact). The
// same conversion as the runtime's dia_convert (checkpoint::convert_file), which a
// controller build without the trainer has; docs/RUNTIME.md "bf16 weights".
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include "runtime/checkpoint/checkpoint.h"
#include "trainer/cli/commands.h"
#include "trainer/cli/output_path.h"

namespace dia::cli {

void add_convert_command(CLI::App& app) {
  struct Args {
    std::string weights, in, out;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("convert", "Convert a checkpoint's actor weights to bf16 or back to float32");
  cmd->add_option("--weights", a->weights, "bf16 (round to nearest even) or fp32 (widen, exact)")
      ->required()
      ->check(CLI::IsMember({"bf16", "fp32"}));
  cmd->add_option("in", a->in, "input .dia")->required()->check(CLI::ExistingFile);
  cmd->add_option("out", a->out, "output .dia (written atomically; may equal the input)")->required();
  cmd->callback([a] {
    prepare_output_file("out", a->out);  // output_path.h
    std::string err;
    if (!checkpoint::convert_file(a->in, a->out, a->weights, &err)) throw std::runtime_error(err);
    std::printf("dia convert: wrote %s (actor weights %s)\n", a->out.c_str(), a->weights.c_str());
  });
}

}  // namespace dia::cli
