// `dia finetune --config FILE [key=value ...]` and `dia finetune --resume RUN_DIR`: DPPO or
// DIA fine-tuning (trainer/finetune/finetune.h). Progress on stderr, the run directory on
// stdout.
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "trainer/cli/commands.h"
#include "trainer/finetune/finetune.h"
#include "trainer/finetune/run_dir.h"

namespace dia::cli {

void add_finetune_command(CLI::App& app) {
  struct Args {
    std::string config, resume, dump_dir;
    std::vector<std::string> overrides;
    bool quiet = false, no_plot = false, overwrite = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("finetune", "RL fine-tuning of a pre-trained policy: DPPO or DIA");
  cmd->add_option("--config,-c", a->config, "YAML config, e.g. configs/avoid_m1/ft_dia.yaml")
      ->check(CLI::ExistingFile);
  cmd->add_option("--resume", a->resume, "continue the run in this directory exactly")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("overrides", a->overrides, "key.sub=value overrides, e.g. dia.alpha=0.25 seed=43");
  cmd->add_flag("--overwrite", a->overwrite,
                "logdir already holds a run: delete it and start again (default: refuse)");
  cmd->add_flag("--quiet,-q", a->quiet, "no progress bar");
  cmd->add_flag("--no-plot", a->no_plot, "skip the learning-curve PNG");
  cmd->add_option("--dump-dir", a->dump_dir,
                  "DIA (authors' recipe): write each iteration's Q targets, V_k values and advantages here "
                  "(docs/FINETUNE.md, \"The update's dump\")");
  cmd->callback([a] {
    finetune::FinetuneOptions o;
    o.progress = !a->quiet;
    o.plot = !a->no_plot;
    o.dump_dir = a->dump_dir;
    if (!a->resume.empty()) {
      if (!a->config.empty() || !a->overrides.empty() || a->overwrite)
        throw std::invalid_argument("--resume takes no --config, overrides or --overwrite (the run keeps its own)");
      if (!finetune::is_run_dir(a->resume))
        throw std::invalid_argument(a->resume + " holds no dia run (no .dia_run, or config.yaml + checkpoint/latest)");
      // One process per run directory, held until this process ends.
      const finetune::RunDirLock lock(a->resume);
      auto ft = finetune::Finetuner::resume(a->resume);
      if (o.progress)
        std::fprintf(stderr, "dia finetune: resuming %s at iteration %d\n", a->resume.c_str(), ft->next_iteration());
      ft->run(o);
      std::printf("%s\n", a->resume.c_str());
      return;
    }
    if (a->config.empty()) throw std::invalid_argument("dia finetune needs --config FILE or --resume RUN_DIR");
    const std::string dir = finetune::run_finetune_from_config(
        a->config, a->overrides, o, a->overwrite ? finetune::ExistingRun::kOverwrite : finetune::ExistingRun::kRefuse);
    std::printf("%s\n", dir.c_str());
  });
}

}  // namespace dia::cli
