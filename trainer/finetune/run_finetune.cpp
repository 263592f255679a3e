// `dia finetune` front end: configuration, base policy (loaded, or trained on generated
// demonstrations for the demo config), then the Finetuner.
#include <cstdio>
#include <filesystem>

#include "models/avoid/avoid_demos.h"
#include "runtime/checkpoint/checkpoint.h"
#include "trainer/bc/bc.h"
#include "trainer/dataset/from_demos.h"
#include "trainer/dataset/robomimic_hdf5.h"
#include "trainer/finetune/finetune.h"
#include "trainer/finetune/run_dir.h"

namespace fs = std::filesystem;

namespace dia::finetune {

namespace {
// Scripted Avoid demonstrations -> robomimic HDF5 with the single obs key "state", the
// layout `dia demos` writes (trainer/dataset/from_demos.h).
void write_avoid_demos(const std::string& path, const std::string& variant, int episodes, uint64_t seed) {
  const auto demos = models::avoid::make_demos(variant, episodes, seed);
  const data::DemoSet set = data::demo_set_from(
      "avoid", "{\"env_name\": \"avoid\", \"variant\": \"" + variant + "\", \"obs_keys\": [\"state\"]}", demos);
  data::write_robomimic_hdf5(path, set);
}
}  // namespace

std::string run_finetune_from_config(const std::string& config_path,
                                     const std::vector<std::string>& overrides,
                                     const FinetuneOptions& opt) {
  return run_finetune_from_config(config_path, overrides, opt, ExistingRun::kRefuse);
}

std::string run_finetune_from_config(const std::string& config_path, const std::vector<std::string>& overrides,
                                     const FinetuneOptions& opt, ExistingRun mode) {
  auto c = config::Config::from_file(config_path, overrides);
  FinetuneConfig cfg = load_finetune_config(c);
  // The effective configuration: the getters recorded every default they applied, so
  // config.yaml in the run states every value the run used (issue 12).
  const std::string text = c.dump();
  // Before anything is written: a directory meant for this run, this process's alone.
  check_run_dir_path(cfg.logdir);
  check_fresh_run_dir(cfg.logdir, mode);  // before the lock file: a refused dir stays untouched
  const RunDirLock lock(cfg.logdir);
  prepare_fresh_run_dir(cfg.logdir, mode, lock);
  std::string base_path = cfg.base_policy_path;
  if (base_path.empty()) {
    // Demo path: generate demonstrations, pre-train a small BC policy, fine-tune it.
    const fs::path boot = fs::path(cfg.logdir) / "bootstrap";
    fs::create_directories(boot);
    const std::string demos = (boot / "demos.hdf5").string();
    if (opt.progress)
      std::fprintf(stderr, "dia finetune: generating %lld Avoid %s demonstrations -> %s\n",
                   static_cast<long long>(cfg.bootstrap_demos_episodes), cfg.bootstrap_demos_variant.c_str(),
                   demos.c_str());
    write_avoid_demos(demos, cfg.bootstrap_demos_variant, static_cast<int>(cfg.bootstrap_demos_episodes), cfg.seed);
    auto pc = config::Config::from_file(cfg.bootstrap_pretrain_config,
                                        {"train_dataset_path=" + demos, "logdir=" + (boot / "pretrain").string()});
    const bc::BcConfig bcfg = bc::load_bc_config(pc);
    if (opt.progress) std::fprintf(stderr, "dia finetune: BC pre-training (%s)\n", cfg.bootstrap_pretrain_config.c_str());
    bc::run_pretrain(bcfg, pc.dump(), &base_path);
  }
  PolicyModel base;
  std::string err;
  if (!checkpoint::read_file(base_path, &base, &err)) throw std::runtime_error(err);
  Finetuner ft(cfg, std::move(base), text);
  ft.run(opt);
  return cfg.logdir;
}

}  // namespace dia::finetune
