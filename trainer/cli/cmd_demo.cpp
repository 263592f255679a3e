// `dia demo`: the embedded default job (README's first command).
//
// By default a short DIA fine-tuning run on Avoid M1, from nothing: generate scripted
// demonstrations, pre-train a small BC policy, fine-tune it with DIA (configs/demo/, whose
// YAML is compiled into the program so it runs from any directory), then load the
// fine-tuned checkpoint through the C ABI exactly as a controller would (include/dia.h,
// libdia.so) and time its chains. `--runtime-only` skips training and times a
// random-weight checkpoint of the Avoid configuration instead (issue 2's runtime demo).
#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cerrno>
#include <cmath>
#include <memory>
#include <cstring>
#include <fstream>
#include <iterator>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "dia.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "trainer/cli/commands.h"
#include "trainer/cli/output_path.h"
#include "trainer/cli/numeric_options.h"
#include "trainer/config/config.h"
#include "trainer/finetune/finetune.h"
#include "trainer/finetune/run_dir.h"

namespace dia::cli::embedded {
extern const char* const kDemoFinetuneYaml;  // configs/demo/ft_dia.yaml
extern const char* const kDemoPretrainYaml;  // configs/demo/pretrain.yaml
}  // namespace dia::cli::embedded

namespace dia::cli {

struct RuntimeDemoOptions {
  int calls = 500;          // act calls per mode
  uint64_t seed = 0;        // session seed; the weights use seed + 1
  std::string keep_path;    // non-empty: also copy the checkpoint there
  std::string checkpoint;   // non-empty: time this checkpoint instead of random weights
};

namespace {

// A mkdtemp directory removed on every way out of its scope (issue 12: an exception after
// mkdtemp, e.g. an unwritable --keep path, leaked a 4 MB directory per call).
class TempDir {
 public:
  explicit TempDir(const char* prefix) {
    std::string t = (std::filesystem::temp_directory_path() / (std::string(prefix) + "-XXXXXX")).string();
    if (!mkdtemp(t.data())) throw std::runtime_error("cannot create a temporary directory: " + std::string(std::strerror(errno)));
    path_ = t;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

void check(dia_status st, const char* what) {
  if (st != DIA_OK)
    throw std::runtime_error(std::string(what) + ": " + dia_status_string(st) + ": " + dia_last_error_message());
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5))];
}

}  // namespace

// Returns 0 on success; throws std::runtime_error with the ABI's message on failure.
int run_runtime_demo(const RuntimeDemoOptions& opt) {
  if (opt.calls < 1) throw std::runtime_error("--calls must be >= 1");
  // 1. The checkpoint to time: the given one, or random weights of the Avoid configuration
  //    (obs 4, act 2, Ta 4, residual [512]^3 ReLU, time_dim 16, K 20, K_ft 10: the
  //    defaults of RandomModelSpec) written to a temporary directory.
  std::unique_ptr<TempDir> dir;
  std::string path = opt.checkpoint;
  if (path.empty()) {
    checkpoint::RandomModelSpec spec;
    spec.task_name = "avoid (random weights)";
    spec.creator = std::string("dia ") + dia_version_string() + " demo";
    const PolicyModel model = checkpoint::make_random_model(spec, opt.seed + 1);
    dir = std::make_unique<TempDir>("dia-demo");
    path = (dir->path() / "avoid_random.dia").string();
    checkpoint::write_file_atomic(path, model);
    if (!opt.keep_path.empty()) checkpoint::write_file_atomic(opt.keep_path, model);
    std::printf("dia %s: wrote %s (%ju bytes)\n", dia_version_string(), path.c_str(),
                static_cast<uintmax_t>(std::filesystem::file_size(path)));
  }

  // 2. Load through the C ABI and query it.
  dia_policy* policy = nullptr;
  check(dia_policy_load_file(path.c_str(), &policy), "dia_policy_load_file");
  dia_policy_info info;
  info.struct_size = sizeof info;
  check(dia_policy_get_info(policy, &info), "dia_policy_get_info");
  std::printf("policy '%s': obs %d x %d, action chunk %d x %d, K = %d (fine-tuned %d)\n", info.task_name,
              info.cond_steps, info.obs_dim, info.horizon_steps, info.action_dim, info.denoising_steps,
              info.ft_denoising_steps);
  const size_t obs_len = static_cast<size_t>(info.cond_steps) * static_cast<size_t>(info.obs_dim);
  const size_t act_len = static_cast<size_t>(info.horizon_steps) * static_cast<size_t>(info.action_dim);
  // Avoid's observation: desired (x, y), actual (x, y) at the start position (TASKS.md).
  std::vector<float> obs(obs_len, 0.0f);
  const float start[4] = {0.525f, -0.28f, 0.525f, -0.28f};
  for (size_t i = 0; i < obs_len; ++i) obs[i] = start[i % 4];
  std::vector<float> action(act_len);

  // 3. Act in both modes and time each chain.
  for (int deterministic = 0; deterministic < 2; ++deterministic) {
    dia_session_params params = dia_session_default_params();
    params.seed = opt.seed;
    params.deterministic = deterministic;
    dia_session* session = nullptr;
    check(dia_session_create(policy, &params, &session), "dia_session_create");
    std::vector<double> us;
    us.reserve(static_cast<size_t>(opt.calls));
    for (int i = 0; i < opt.calls; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      const dia_status st = dia_policy_act(session, obs.data(), obs_len, action.data(), act_len);
      const auto t1 = std::chrono::steady_clock::now();
      if (st != DIA_OK) {
        dia_session_free(session);
        dia_policy_free(policy);
        check(st, "dia_policy_act");
      }
      us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
    std::printf("%-13s %d chains: p50 %.1f us, p99 %.1f us per chain; last action chunk:",
                deterministic ? "deterministic" : "exploring", opt.calls, percentile(us, 0.5),
                percentile(us, 0.99));
    for (size_t t = 0; t < static_cast<size_t>(info.horizon_steps); ++t) {
      std::printf(" (");
      for (size_t d = 0; d < static_cast<size_t>(info.action_dim); ++d)
        std::printf("%s%+.4f", d ? ", " : "", action[t * static_cast<size_t>(info.action_dim) + d]);
      std::printf(")");
    }
    std::printf("\n");
    dia_session_free(session);
  }
  dia_policy_free(policy);
  return 0;
}

namespace {

void write_text(const std::filesystem::path& path, const char* text) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw std::runtime_error("cannot write " + path.string());
  const size_t n = std::strlen(text);
  const bool ok = std::fwrite(text, 1, n, f) == n;
  if (std::fclose(f) != 0 || !ok) throw std::runtime_error("cannot write " + path.string());
}

}  // namespace

struct FinetuneDemoOptions {
  std::string out = "runs/demo";       // run directory
  std::vector<std::string> overrides;  // key=value, as for `dia finetune`
};

// The DIA fine-tuning demo; returns the fine-tuned checkpoint's path.
std::string run_finetune_demo(const FinetuneDemoOptions& opt) {
  namespace fs = std::filesystem;
  // The embedded YAML goes to a temporary directory, not into the run directory: the run
  // directory must be new, empty or an earlier demo run when the run starts (run_dir.h).
  // A copy is kept in the run as demo_config/ afterwards.
  if (finetune::is_run_dir(opt.out) && !fs::exists(fs::path(opt.out) / "demo_config"))
    throw std::runtime_error("--out " + opt.out + " holds a dia run that is not a demo run; the demo replaces only "
                             "its own earlier runs (give another --out)");
  const TempDir tmp("dia-demo-config");
  const fs::path cfg_dir = tmp.path();
  write_text(cfg_dir / "ft_dia.yaml", embedded::kDemoFinetuneYaml);
  write_text(cfg_dir / "pretrain.yaml", embedded::kDemoPretrainYaml);
  std::vector<std::string> overrides = {"logdir=" + opt.out,
                                        "bootstrap.pretrain_config=" + (cfg_dir / "pretrain.yaml").string()};
  overrides.insert(overrides.end(), opt.overrides.begin(), opt.overrides.end());

  finetune::FinetuneOptions fo;
  double bc_return = std::nan(""), bc_success = std::nan("");
  fo.on_iteration = [&](const finetune::IterationMetrics& m) {
    if (m.itr == 0) {  // iteration 0 evaluates before any update: the BC policy
      bc_return = m.eval_return;
      bc_success = m.eval_success;
    }
  };
  // Running the demo again replaces the previous demo run in --out (never another run:
  // a non-empty directory that holds no dia run is refused).
  const std::string run_dir = finetune::run_finetune_from_config((cfg_dir / "ft_dia.yaml").string(), overrides, fo,
                                                                 finetune::ExistingRun::kOverwrite);
  fs::create_directories(fs::path(run_dir) / "demo_config");
  for (const char* f : {"ft_dia.yaml", "pretrain.yaml"})
    fs::copy_file(cfg_dir / f, fs::path(run_dir) / "demo_config" / f, fs::copy_options::overwrite_existing);
  // checkpoint/latest names the iteration of the last complete save (trainer/finetune).
  std::string tag;
  {
    std::ifstream latest(fs::path(run_dir) / "checkpoint" / "latest");
    if (!(latest >> tag)) throw std::runtime_error(run_dir + ": the demo wrote no checkpoint");
  }
  const std::string checkpoint_path = (fs::path(run_dir) / "checkpoint" / ("policy_" + tag + ".dia")).string();
  double ft_return = std::nan(""), ft_success = std::nan("");
  {
    std::ifstream f(fs::path(run_dir) / "final_eval.json");
    const std::string json((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    auto number_after = [&](const std::string& key) {
      const size_t at = json.find("\"" + key + "\":");
      return at == std::string::npos ? std::nan("") : std::atof(json.c_str() + at + key.size() + 3);
    };
    ft_return = number_after("mean_return");
    ft_success = number_after("success_rate");
  }
  // The method the run used (`dia demo method=dppo` runs DPPO), read back from the config
  // the run wrote, so the labels say what was run.
  const std::string method =
      config::Config::from_file((fs::path(run_dir) / "config.yaml").string(), {}).get_string("method", "dia",
                                                                                            {"dia", "dppo"});
  const std::string name = method == "dppo" ? "DPPO" : "DIA";
  std::printf("\n%s fine-tuning demo on Avoid M1 (deterministic evaluation, 50 episodes):\n", name.c_str());
  std::printf("  behaviour cloning : return %7.2f, success %.2f\n", bc_return, bc_success);
  std::printf("  after %-4s        : return %7.2f, success %.2f\n", name.c_str(), ft_return, ft_success);
  std::printf("  run directory     : %s (metrics.csv, metrics.jsonl, learning_curve.png, critics.png)\n", run_dir.c_str());
  std::printf("  fine-tuned policy : %s\n", checkpoint_path.c_str());
  std::printf("  paths plot        : dia eval --checkpoint %s --task avoid --deterministic --paths-png paths.png\n\n",
              checkpoint_path.c_str());
  return checkpoint_path;
}

void add_demo_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "demo", "Short DIA fine-tuning demo on Avoid M1, then the result run through the C ABI");
  auto opt = std::make_shared<RuntimeDemoOptions>();
  auto ft = std::make_shared<FinetuneDemoOptions>();
  auto runtime_only = std::make_shared<bool>(false);
  cmd->add_flag("--runtime-only", *runtime_only,
                "Skip training: time a random-weight Avoid checkpoint through the C ABI");
  cmd->add_option("--out", ft->out, "Run directory of the fine-tuning demo")->capture_default_str();
  cmd->add_option("--calls", opt->calls, "Act calls per sampling mode when timing")
      ->capture_default_str()
      ->check(positive_int());
  cmd->add_option("--seed", opt->seed, "Session seed when timing (random weights use seed + 1)")
      ->capture_default_str()
      ->check(seed_value());
  cmd->add_option("--keep", opt->keep_path, "--runtime-only: also write the random checkpoint here");
  cmd->add_option("overrides", ft->overrides, "key=value overrides of the demo's fine-tuning config");
  cmd->callback([opt, ft, runtime_only] {
    if (!opt->keep_path.empty()) prepare_output_file("--keep", opt->keep_path);  // before any work (output_path.h)
    if (!*runtime_only) opt->checkpoint = run_finetune_demo(*ft);
    run_runtime_demo(*opt);
  });
}

}  // namespace dia::cli
