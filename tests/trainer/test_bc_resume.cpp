// `dia pretrain --resume` (trainer/bc/bc_state.h): a BC run interrupted after a saved epoch
// and resumed ends exactly as the uninterrupted run, in its checkpoint's bytes and its
// metrics rows; a damaged state or a run without one is refused with a message.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "runtime/rng.h"
#include "trainer/bc/bc.h"
#include "trainer/bc/bc_state.h"
#include "trainer/config/config.h"
#include "trainer/dataset/robomimic_hdf5.h"
#include "bc_test_util.h"

namespace dia::test {
namespace {

namespace fs = std::filesystem;

fs::path tmp_dir() {
  const auto d = fs::temp_directory_path() / ("dia_test_bc_resume_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

// 3 episodes of 30 steps: 87 chunks, 6 minibatches of 16 per epoch.
data::DemoSet small_set() { return deterministic_set(3, 30, 4); }

// 6 epochs of 6 minibatches, the EMA averaging every 4th step from epoch 3, a state every
// 2 epochs: the resume must restore the step count, both streams, AdamW and the EMA.
std::string config_yaml(const std::string& h5, const fs::path& logdir) {
  return R"(
env: synthetic
obs_dim: 2
action_dim: 1
horizon_steps: 2
act_steps: 2
cond_steps: 1
denoising_steps: 10
seed: 5
train_dataset_path: )" + h5 + R"(
logdir: )" + logdir.string() + R"(
train:
  n_epochs: 6
  batch_size: 16
  learning_rate: 1e-3
  weight_decay: 1e-6
  lr_scheduler: {first_cycle_steps: 6, warmup_steps: 1, min_lr: 1e-4}
  epoch_start_ema: 3
  update_ema_freq: 4
  save_model_freq: 2
model:
  network: {mlp_dims: [16, 16, 16], time_dim: 8, residual_style: true, activation_type: Mish}
ema: {decay: 0.9}
)";
}

std::string read_all(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// metrics.csv without the wall-time column.
std::string rows_without_time(const fs::path& csv) {
  std::ifstream f(csv);
  std::string line, out;
  while (std::getline(f, line)) out += line.substr(0, line.rfind(',')) + "\n";
  return out;
}

std::string pretrain(const fs::path& dir, const std::string& h5) {
  config::Config cfg = config::Config::from_string(config_yaml(h5, dir));
  std::string out;
  bc::run_pretrain(bc::load_bc_config(cfg), cfg.dump(), &out, false);
  return out;
}

}  // namespace

TEST(BcResume, ResumedRunEqualsUninterrupted) {
  const fs::path root = tmp_dir();
  const std::string h5 = (root / "demos.hdf5").string();
  data::write_robomimic_hdf5(h5, small_set());
  const fs::path dir = root / "run";
  const std::string final_path = pretrain(dir, h5);
  const std::string full_bytes = read_all(final_path), full_rows = rows_without_time(dir / "metrics.csv");

  // The same run "killed" after its epoch-4 save: the final checkpoint is gone and
  // checkpoint/latest points at epoch 4 (what a kill during epoch 5 or 6 leaves).
  fs::remove(final_path);
  ASSERT_EQ(read_all(dir / "checkpoint" / "latest"), "4\n");
  std::string out;
  const bc::BcResult r = bc::resume_pretrain(dir.string(), &out, false);
  ASSERT_EQ(r.epochs.size(), 6u);
  EXPECT_EQ(out, final_path);
  EXPECT_TRUE(full_bytes == read_all(out)) << "resumed checkpoint differs from the uninterrupted one";
  EXPECT_EQ(full_rows, rows_without_time(dir / "metrics.csv"));

  // From epoch 2 as well (the EMA still copying then).
  {
    std::ofstream(dir / "checkpoint" / "latest") << "2\n";
  }
  bc::resume_pretrain(dir.string(), &out, false);
  EXPECT_TRUE(full_bytes == read_all(out));
  EXPECT_EQ(full_rows, rows_without_time(dir / "metrics.csv"));
}

TEST(BcResume, DamagedOrMissingStateIsRefused) {
  const fs::path root = tmp_dir() / "bad";
  const std::string h5 = (tmp_dir() / "demos_bad.hdf5").string();
  data::write_robomimic_hdf5(h5, small_set());
  pretrain(root, h5);
  // Truncated state file.
  const fs::path st = root / "checkpoint" / bc::bc_state_file(4);
  std::string bytes = read_all(st);
  {
    std::ofstream(st, std::ios::binary | std::ios::trunc) << bytes.substr(0, bytes.size() / 2);
  }
  EXPECT_THROW(bc::resume_pretrain(root.string(), nullptr, false), std::runtime_error);
  // A run that never saved a state.
  const fs::path empty = tmp_dir() / "empty";
  fs::create_directories(empty);
  try {
    bc::resume_pretrain(empty.string(), nullptr, false);
    ADD_FAILURE() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("nothing to resume"), std::string::npos) << e.what();
  }
  // A state at the last epoch has nothing left to do.
  bc::BcState done;
  done.epoch = 6;
  done.rows.assign(24, 0.0);
  EXPECT_EQ(bc::decode_bc_state(bc::encode_bc_state(done)).epoch, 6);
}

}  // namespace dia::test
