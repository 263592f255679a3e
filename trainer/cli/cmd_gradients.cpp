// `dia gradients --run RUN_DIR [--iteration I]`: the D2 diagnostic of a DIA run (authors'
// recipe; trainer/finetune/finetune.h, Finetuner::diagnose_gradients). The run is resumed
// at its last checkpoint (or iteration I's), one more iteration's rollout and critic fits
// run, and the cosines between the actor gradients from A_out alone, from alpha c A_in
// alone and from the noise control are printed. Nothing in the run directory changes.
#include <cstdio>
#include <memory>
#include <string>

#include "trainer/cli/commands.h"
#include "trainer/cli/numeric_options.h"
#include "trainer/finetune/finetune.h"
#include "trainer/finetune/run_dir.h"

namespace dia::cli {

void add_gradients_command(CLI::App& app) {
  struct Args {
    std::string run;
    int iteration = -1;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("gradients", "DIA: cosines between the actor gradients of A_out, A_in and noise");
  cmd->add_option("--run", a->run, "a DIA run directory (authors' recipe)")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--iteration", a->iteration, "start from this iteration's checkpoint (default: the last)")
      ->check(non_negative_int());
  cmd->callback([a] {
    if (!finetune::is_run_dir(a->run))
      throw std::invalid_argument(a->run + " holds no dia run (no .dia_run, or config.yaml + checkpoint/latest)");
    const finetune::RunDirLock lock(a->run);  // no run may write it meanwhile
    auto ft = finetune::Finetuner::resume(a->run, finetune::EnvSource::kBuiltin, a->iteration);
    const finetune::GradientDiagnostics d = ft->diagnose_gradients();
    std::printf("itr %d cos_in_out %.4f cos_noise_out %.4f self_cos_out %.4f self_cos_in %.4f self_cos_noise %.4f "
                "norm_in_over_out %.4f c %.4g sd_a_in %.4g sd_a_out %.4g\n",
                d.itr, d.cos_in_out, d.cos_noise_out, d.self_cos_out, d.self_cos_in, d.self_cos_noise,
                d.norm_in_over_out, d.c, d.sd_a_in, d.sd_a_out);
  });
}

}  // namespace dia::cli
