// Behaviour-cloning pre-training of the diffusion actor (SPEC 3), as DPPO's
// agent/pretrain/train_diffusion_agent.py: per epoch, shuffled minibatches of chunks,
// loss = MSE(net(x_t, t, obs), eps) with t ~ U{0..K-1}, eps ~ N(0, I),
// x_t = sqrt(abar_t) x0 + sqrt(1 - abar_t) eps; AdamW; after every update_ema_freq-th
// optimiser step the EMA moves (a copy while epoch < epoch_start_ema; ema_step below);
// after the epoch the LR scheduler steps. The result is a PolicyModel whose two actors hold
// the EMA weights.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "runtime/ddpm.h"
#include "runtime/model.h"
#include "trainer/config/config.h"
#include "trainer/dataset/sequence.h"
#include "trainer/nn/networks.h"

namespace dia::bc {

struct BcConfig {
  // Shapes (DPPO top-level keys).
  Dimensions dims;          // obs_dim, action_dim, horizon_steps, act_steps, cond_steps
  int denoising_steps = 20;  // K
  float denoised_clip_value = 1.0f;  // model.denoised_clip_value
  float randn_clip_value = 3.0f;     // model.randn_clip_value
  std::optional<float> final_action_clip_value;  // model.final_action_clip_value
  nn::NetworkConfig network;         // model.network.*
  // train.*
  int64_t n_epochs = 1;
  int64_t batch_size = 16;
  double learning_rate = 1e-4;
  double weight_decay = 1e-6;
  int64_t first_cycle_steps = 1;  // train.lr_scheduler.*
  int64_t warmup_steps = 0;
  double min_lr = 1e-5;
  int64_t epoch_start_ema = 20;
  int64_t update_ema_freq = 10;
  int64_t save_model_freq = 0;  // 0 = only at the end; else also logdir/checkpoint/state_<epoch>.dia
  int64_t log_freq = 1;         // train.log_freq: epochs between plain (non-TTY) progress lines
  double ema_decay = 0.995;     // ema.decay
  // Data and run.
  std::string train_dataset_path;       // robomimic HDF5 (docs/DATASETS.md)
  std::vector<std::string> obs_keys;    // train_dataset.obs_keys: order of obs columns; empty = all, sorted
  int64_t max_n_episodes = 0;           // train_dataset.max_n_episodes; 0 = all
  uint64_t seed = 42;
  std::string logdir;                   // metrics.csv and the checkpoint go here
  std::string env;                      // task name, stored in the checkpoint metadata
};

// Reads every BC key from cfg (typed, ranged), ignores DPPO's bookkeeping blocks
// (hydra, wandb, defaults, _target_, device, name, transition_dim, ...), then
// cfg.check_all_used(). Throws config::ConfigError naming the key.
BcConfig load_bc_config(config::Config& cfg);

struct EpochStats {
  int64_t epoch;  // 1-based as in DPPO
  double loss;    // mean over the epoch's minibatches
  double lr;      // learning rate the epoch trained with
  double seconds; // wall time since the start
};

struct BcState;  // bc_state.h

struct BcOptions {
  bool progress = true;           // progress bar on stderr (plain lines when not a TTY)
  std::string metrics_csv;        // per-epoch metrics; empty = none
  std::string checkpoint_path;    // final .dia; empty = do not write
  std::string config_text;        // stored in the checkpoint metadata
  std::function<void(const EpochStats&)> on_epoch;  // optional observer (tests)
  const BcState* resume = nullptr;  // continue from this state (bc_state.h); must match cfg
};

struct BcResult {
  PolicyModel model;  // both actors = EMA weights; normalization, schedule, metadata filled
  std::vector<EpochStats> epochs;
};

// DPPO's EMA cadence (agent/pretrain/train_diffusion_agent.py, SPEC 3): after the optimiser
// step with 0-based global index cnt_batch, the EMA moves when cnt_batch % update_ema_freq
// == 0 (the first step included), copying while the 1-based epoch < epoch_start_ema.
enum class EmaStep { kNone, kCopy, kAverage };
EmaStep ema_step(int64_t cnt_batch, int64_t epoch, const BcConfig& cfg);

// Trains on an already-built dataset (its normalisation goes into the model).
BcResult train_bc(const BcConfig& cfg, const data::ChunkDataset& dataset, const Normalization& norm,
                  const BcOptions& opt = {});

// Reads cfg.train_dataset_path, builds the dataset, trains, writes logdir/config.yaml,
// logdir/metrics.csv and logdir/checkpoint/final.dia (the path is returned in
// *checkpoint_path if given). With train.save_model_freq > 0, every save_model_freq epochs
// also checkpoint/state_<epoch>.dia (the EMA policy), checkpoint/bc_state_<epoch>.bin (the
// trainer state) and checkpoint/latest.
BcResult run_pretrain(const BcConfig& cfg, const std::string& config_text, std::string* checkpoint_path = nullptr,
                      bool progress = true, const BcState* resume = nullptr);

// `dia pretrain --resume RUN_DIR`: the run's config.yaml and its latest BC state; continues
// to train.n_epochs and ends as the uninterrupted run would have, bit for bit.
BcResult resume_pretrain(const std::string& run_dir, std::string* checkpoint_path = nullptr, bool progress = true);

// The SPEC 3 loss on one minibatch: fills x_t, eps, t from rng; returns the loss and, if
// backward, accumulates dLoss/dparams into the actor. Exposed for tests and the bench.
double bc_loss_step(nn::DiffusionMlp<float>& actor, const StepCoefficients& coef, int denoising_steps,
                    const nn::Mat<float>& x0, const nn::Mat<float>& obs, PhiloxStream& rng, bool backward);

}  // namespace dia::bc
