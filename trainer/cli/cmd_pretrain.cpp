// `dia pretrain --config configs/<task>/pretrain.yaml [key.sub=value ...]`: behaviour
// cloning of the diffusion actor (SPEC 3, trainer/bc/bc.h); `dia pretrain --resume RUN_DIR`
// continues an interrupted run exactly (trainer/bc/bc_state.h). The config uses DPPO's key
// names; unknown keys and bad values stop the run before any work, naming the key.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "trainer/bc/bc.h"
#include "trainer/cli/commands.h"
#include "trainer/config/config.h"

namespace dia::cli {

void add_pretrain_command(CLI::App& app) {
  struct Args {
    std::string config;
    std::string resume;
    std::vector<std::string> overrides;
    bool quiet = false;
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("pretrain", "Behaviour-cloning pre-training of the diffusion policy (writes a .dia)");
  auto* config = cmd->add_option("--config,-c", args->config,
                                 "YAML config (DPPO key names), e.g. configs/avoid_m1/pretrain.yaml")
                     ->check(CLI::ExistingFile);
  auto* resume = cmd->add_option("--resume", args->resume,
                                 "continue the run in this directory from its last saved epoch "
                                 "(train.save_model_freq > 0); ends as the uninterrupted run would")
                     ->check(CLI::ExistingDirectory);
  config->excludes(resume);
  resume->excludes(config);
  cmd->add_option("overrides", args->overrides, "key.sub=value overrides, e.g. train.n_epochs=100");
  cmd->add_flag("--quiet,-q", args->quiet, "no progress output");
  cmd->callback([args] {
    if (!args->resume.empty()) {
      if (!args->overrides.empty()) throw CLI::ValidationError("--resume", "takes no key=value overrides");
      std::string out;
      const bc::BcResult r = bc::resume_pretrain(args->resume, &out, !args->quiet);
      std::printf("%s\n", out.c_str());
      if (!r.epochs.empty())
        std::fprintf(stderr, "dia pretrain: final epoch loss %.6f; checkpoint %s\n", r.epochs.back().loss, out.c_str());
      return;
    }
    if (args->config.empty()) throw CLI::RequiredError("--config or --resume");
    config::Config cfg = config::Config::from_file(args->config, args->overrides);
    const bc::BcConfig bc_cfg = bc::load_bc_config(cfg);
    std::string out;
    const bc::BcResult r = bc::run_pretrain(bc_cfg, cfg.dump(), &out, !args->quiet);
    std::printf("%s\n", out.c_str());
    if (!r.epochs.empty())
      std::fprintf(stderr, "dia pretrain: final epoch loss %.6f; checkpoint %s; metrics %s/metrics.csv\n",
                   r.epochs.back().loss, out.c_str(), bc_cfg.logdir.c_str());
  });
}

}  // namespace dia::cli
