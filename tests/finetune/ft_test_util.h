// Shared by the fine-tuning loop tests: a small BC policy for Avoid M1, trained once from
// scripted demonstrations and cached as a .dia under the build tree (DIA_TEST_FIXTURE_DIR,
// build/test-fixtures), named by a hash of everything that makes it: the demonstrations'
// settings, every BC setting and the version in dia.h. A changed setting trains a new
// fixture instead of serving an old one; a fresh build tree (CI) always trains its own.
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

#include "dia.h"

#include "models/avoid/avoid_demos.h"
#include "runtime/checkpoint/checkpoint.h"
#include "trainer/bc/bc.h"
#include "trainer/dataset/from_demos.h"
#include "trainer/dataset/sequence.h"

namespace dia::fttest {

// 64-bit FNV-1a of a fixture's description, as 16 hex digits.
inline std::string fixture_key(const std::string& description) {
  uint64_t h = 1469598103934665603ull;
  for (const unsigned char c : description) h = (h ^ c) * 1099511628211ull;
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

// Tiny actor ([64]^3 ReLU residual, time_dim 16, K 10): BC on 40 M1 demonstrations.
inline PolicyModel small_avoid_bc(int denoising_steps = 10, int n_epochs = 30) {
  const char* demo_variant = "m1";
  const int demo_count = 40, demo_seed = 7;
  const auto set = data::demo_set_from("avoid", "", models::avoid::make_demos(demo_variant, demo_count, demo_seed));
  const std::vector<std::string> keys = {"state"};
  const Normalization norm = data::compute_normalization(set, keys);
  data::ChunkDataset ds(set, keys, 4, 1, norm);
  bc::BcConfig c;
  c.dims.obs_dim = 4;
  c.dims.action_dim = 2;
  c.dims.horizon_steps = 4;
  c.dims.act_steps = 4;
  c.dims.cond_steps = 1;
  c.denoising_steps = denoising_steps;
  c.network.mlp_dims = {64, 64, 64};
  c.network.time_dim = 16;
  c.network.activation_type = Activation::kReLU;
  c.network.residual_style = true;
  c.n_epochs = n_epochs;
  c.batch_size = 128;
  c.learning_rate = 1e-3;
  c.weight_decay = 1e-6;
  c.first_cycle_steps = n_epochs;
  c.warmup_steps = 1;
  c.min_lr = 1e-4;
  c.epoch_start_ema = 5;
  c.update_ema_freq = 1;
  c.ema_decay = 0.9;
  c.seed = 3;
  c.env = "avoid";
  std::string d = std::string("avoid demos ") + demo_variant + " " + std::to_string(demo_count) + " seed " +
                  std::to_string(demo_seed) + "; K " + std::to_string(c.denoising_steps) + " mlp";
  for (int w : c.network.mlp_dims) d += " " + std::to_string(w);
  d += " time " + std::to_string(c.network.time_dim) + " act " + std::to_string(static_cast<int>(c.network.activation_type)) +
       " residual " + std::to_string(c.network.residual_style) + " epochs " + std::to_string(c.n_epochs) + " batch " +
       std::to_string(c.batch_size) + " lr " + std::to_string(c.learning_rate) + " wd " + std::to_string(c.weight_decay) +
       " cycle " + std::to_string(c.first_cycle_steps) + " warmup " + std::to_string(c.warmup_steps) + " min_lr " +
       std::to_string(c.min_lr) + " ema " + std::to_string(c.epoch_start_ema) + "/" + std::to_string(c.update_ema_freq) +
       "/" + std::to_string(c.ema_decay) + " seed " + std::to_string(c.seed) + " dia " + std::to_string(DIA_VERSION);
  const std::filesystem::path dir = DIA_TEST_FIXTURE_DIR;
  const std::string path = (dir / ("ft_test_bc_" + fixture_key(d) + ".dia")).string();
  PolicyModel m;
  std::string err;
  if (std::filesystem::exists(path) && checkpoint::read_file(path, &m, &err)) return m;
  bc::BcOptions o;
  o.progress = false;
  m = bc::train_bc(c, ds, norm, o).model;
  std::filesystem::create_directories(dir);
  checkpoint::write_file_atomic(path, m);  // two test processes may race here: the last rename wins
  return m;
}

// The fine-tuning tests' small, fast configuration: 10 envs x 25 decisions, K 10, K_ft 5,
// small critics, with the BC policy below. extra is appended (more YAML keys). DIA runs the
// authors' recipe (minibatches of pairs; Q and V_k minibatches of 100 decisions, the last of
// each epoch partial), or with v2 = true the v2 recipe with its whole-decision minibatches.
inline std::string small_avoid_yaml(const std::string& method, const std::string& logdir, const std::string& extra = "",
                                    bool v2 = false) {
  const std::string batch = v2 ? "  batch_size: 125\n  batch_size_unit: decisions\n" : "  batch_size: 625\n";
  const std::string dia = v2 ? R"(dia:
  recipe: v2
  q_heads: 2
  q_update_epochs: 3
  vk_update_epochs: 3
  q_network: {mlp_dims: [32, 32, 32]}
  vk_network: {mlp_dims: [32, 32, 32], time_dim: 32}
)"
                             : R"(dia:
  critic_q: {mlp_dims: [32, 32, 32], n_heads: 2}
  q_update_epochs: 3
  q_minibatch_size: 100
  v_inner_update_epochs: 3
  v_inner_minibatch_size: 100
  critic_v_inner: {mlp_dims: [32, 32, 32], time_dim: 32}
)";
  return "method: " + method + "\nseed: 5\nname: t\nlogdir: " + logdir + "\n" + R"(base_policy_path: unused
env_name: avoid
denoising_steps: 10
ft_denoising_steps: 5
horizon_steps: 4
act_steps: 4
obs_dim: 4
action_dim: 2
env:
  n_envs: 10
  n_threads: 2
  reset_at_iteration: true
train:
  n_train_itr: 3
  n_critic_warmup_itr: 1
  n_steps: 25
  gamma: 0.99
  actor_lr: 1e-4
  critic_lr: 1e-3
  actor_lr_scheduler: {first_cycle_steps: 100, warmup_steps: 2, min_lr: 1e-5}
  critic_lr_scheduler: {first_cycle_steps: 100, warmup_steps: 2, min_lr: 1e-3}
  save_model_freq: 1
  val_freq: 0
)" + batch + R"(  update_epochs: 3
  target_kl: 1
model:
  gamma_denoising: 0.95
  clip_ploss_coef: 0.1
  clip_ploss_coef_base: 0.1
  clip_ploss_coef_rate: 1
  critic: {mlp_dims: [32, 32, 32], activation_type: Mish, residual_style: true}
)" + dia + extra;
}

}  // namespace dia::fttest
