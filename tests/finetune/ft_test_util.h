// Shared by the fine-tuning loop tests: a small BC policy for Avoid M1, trained once from
// scripted demonstrations and cached as a .dia in the test's working directory.
#pragma once

#include <filesystem>
#include <string>

#include "models/avoid/avoid_demos.h"
#include "runtime/checkpoint/checkpoint.h"
#include "trainer/bc/bc.h"
#include "trainer/dataset/from_demos.h"
#include "trainer/dataset/sequence.h"

namespace dia::fttest {

// Tiny actor ([64]^3 ReLU residual, time_dim 16, K 10): BC on 40 M1 demonstrations.
inline PolicyModel small_avoid_bc(int denoising_steps = 10, int n_epochs = 30) {
  const std::string path = "ft_test_bc_k" + std::to_string(denoising_steps) + "_e" +
                           std::to_string(n_epochs) + ".dia";
  PolicyModel m;
  std::string err;
  if (std::filesystem::exists(path) && checkpoint::read_file(path, &m, &err)) return m;
  const auto set = data::demo_set_from("avoid", "", models::avoid::make_demos("m1", 40, 7));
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
  bc::BcOptions o;
  o.progress = false;
  m = bc::train_bc(c, ds, norm, o).model;
  checkpoint::write_file_atomic(path, m);
  return m;
}

}  // namespace dia::fttest
