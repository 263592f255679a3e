// `dia demo`: the embedded default job (README's first command).
//
// For now it is the runtime demo of issue 2: write a random-weight checkpoint of the Avoid
// configuration (SPEC 2 shapes, PyTorch-default init) to a temporary directory, load it
// through the C ABI exactly as a controller would (include/dia.h, libdia.so), act a few
// hundred times in exploring and deterministic mode, and print per-chain latency (p50,
// p99) and a sample action. The fine-tuning demo will replace the default later;
// run_runtime_demo() stays callable on its own (and `dia demo --runtime-only`).
#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "dia.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "trainer/cli/commands.h"

namespace dia::cli {

struct RuntimeDemoOptions {
  int calls = 500;          // act calls per mode
  uint64_t seed = 0;        // session seed; the weights use seed + 1
  std::string keep_path;    // non-empty: also copy the checkpoint there
};

namespace {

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
  // 1. A random-weight Avoid checkpoint (obs 4, act 2, Ta 4, residual [512]^3 ReLU,
  //    time_dim 16, K 20, K_ft 10: the defaults of RandomModelSpec).
  checkpoint::RandomModelSpec spec;
  spec.task_name = "avoid (random weights)";
  spec.creator = std::string("dia ") + dia_version_string() + " demo";
  const PolicyModel model = checkpoint::make_random_model(spec, opt.seed + 1);
  std::string dir_template = (std::filesystem::temp_directory_path() / "dia-demo-XXXXXX").string();
  if (!mkdtemp(dir_template.data())) throw std::runtime_error("cannot create a temporary directory");
  const std::filesystem::path dir = dir_template;
  const std::string path = (dir / "avoid_random.dia").string();
  checkpoint::write_file_atomic(path, model);
  if (!opt.keep_path.empty()) checkpoint::write_file_atomic(opt.keep_path, model);
  std::printf("dia %s: wrote %s (%ju bytes)\n", dia_version_string(), path.c_str(),
              static_cast<uintmax_t>(std::filesystem::file_size(path)));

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
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  return 0;
}

void add_demo_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "demo", "Runtime demo: random-weight Avoid checkpoint, loaded and run through the C ABI");
  auto opt = std::make_shared<RuntimeDemoOptions>();
  auto runtime_only = std::make_shared<bool>(false);
  cmd->add_flag("--runtime-only", *runtime_only,
                "Run only the runtime part (load, act, latency); the default for now");
  cmd->add_option("--calls", opt->calls, "Act calls per sampling mode")->capture_default_str();
  cmd->add_option("--seed", opt->seed, "Session seed (weights use seed + 1)")->capture_default_str();
  cmd->add_option("--keep", opt->keep_path, "Also write the random checkpoint to this path");
  cmd->callback([opt] { run_runtime_demo(*opt); });
}

}  // namespace dia::cli
