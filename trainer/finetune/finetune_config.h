// The fine-tuning configuration, read from YAML with DPPO's key names (SPEC preamble;
// DPPO's cfg/d3il/finetune/avoid_m1/ft_ppo_diffusion_mlp.yaml is the layout). DIA's own
// keys live under `dia:`. Every key is read through trainer/config's typed getters, so an
// unknown or misspelt key is an error naming it.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "runtime/model.h"
#include "trainer/config/config.h"
#include "trainer/nn/networks.h"

namespace dia::finetune {

enum class Method { kDppo, kDia };
// dia.recipe (docs/FINETUNE.md, "DIA: the two recipes"): the authors' public implementation
// (the default) or v2, this project's earlier reading of the paper (kept to reproduce the
// studies run with it).
enum class DiaRecipe { kAuthors, kV2 };
// train.batch_size_unit (docs/FINETUNE.md, "Minibatches"): pairs = (decision, fine-tuned
// step) pairs drawn uniformly, as DPPO's current loss and the authors' agent sample them;
// decisions = whole decisions (old DPPO); samples = pairs counted, whole decisions drawn.
enum class BatchUnit { kPairs, kDecisions, kSamples };
enum class QAggregation { kMean, kMin };          // dia.q_aggregation (authors' recipe)
enum class InnerTarget { kQ, kGaeReturn };      // dia.inner_target: q | gae_return
// dia.inner_deltas: td | gaussian (N(0,1) deltas through the inner GAE) | noise (the scaled
// inner advantage replaced by independent Gaussian noise of its sd: the authors' ablation)
enum class InnerDeltas { kTd, kGaussian, kNoise };
enum class QTargetUpdate { kIteration, kStep }; // dia.q_target_update (trainer/finetune/q_update.h)
enum class QTarget { kTd0, kGaeReturn };        // dia.q_target: td0 | gae_return (SPEC 6.1)

struct LrSchedule {  // train.*_lr_scheduler (DPPO's CosineAnnealingWarmupRestarts)
  int64_t first_cycle_steps = 100;
  int64_t warmup_steps = 10;
  double min_lr = 1e-5;
};

struct FinetuneConfig {
  Method method = Method::kDia;
  uint64_t seed = 42;
  std::string name;          // run name
  std::string logdir;        // run directory (metrics, checkpoints, plots)
  std::string base_policy_path;  // pre-trained .dia (BC)
  // When base_policy_path is empty: BC pre-training run first (demo config).
  std::string bootstrap_pretrain_config;  // pretrain YAML
  std::string bootstrap_demos_variant;    // Avoid variant for generated demos (m1..m3)
  int64_t bootstrap_demos_episodes = 0;

  // Shapes (checked against the checkpoint).
  int denoising_steps = 20, ft_denoising_steps = 10;
  int horizon_steps = 4, act_steps = 4, cond_steps = 1, obs_dim = 0, action_dim = 0;

  // env.*
  std::string env_name = "avoid";
  int n_envs = 50;
  int n_threads = 2;           // env.n_threads (ours): VecEnv worker threads
  int train_n_threads = 2;     // train.n_threads (ours): the trainer's threads (update, advantages, critics)
  int max_episode_steps = 0;   // 0 = the task's own
  // env.plant / env.timing / env.collision_check (ours; Avoid only, models/env.h EnvOptions):
  // D3IL's tracking plant and step timing by default, the session-1 Avoid with
  // stiff / post / substep.
  std::string plant = "tracking", timing = "d3il", collision_check = "step";
  // env.robot (ours; Kitchen only, models/README.md "Kitchen on the arm"): panda or gripper.
  std::string robot = "panda";
  bool reset_at_iteration = true;
  std::optional<double> best_reward_threshold_for_success;  // default: the task's

  // train.*
  int n_train_itr = 51;
  int n_critic_warmup_itr = 1;
  int n_steps = 25;
  double gamma = 0.99;
  double gae_lambda = 0.95;
  double actor_lr = 1e-5, actor_weight_decay = 0;
  LrSchedule actor_lr_scheduler{100, 10, 1e-5};
  double critic_lr = 1e-3, critic_weight_decay = 0;
  LrSchedule critic_lr_scheduler{100, 10, 1e-3};
  int save_model_freq = 100;
  std::vector<int> save_model_itrs;  // train.save_model_itrs (ours): extra checkpoints (the probe's)
  int val_freq = 100;          // deterministic evaluation every val_freq iterations (0 = never)
  int n_eval_envs = 0;         // train.n_eval_envs (ours): 0 = n_envs
  bool reward_scale_running = true;
  double reward_scale_const = 1.0;
  int64_t batch_size = 6250;   // in train.batch_size_unit
  BatchUnit batch_size_unit = BatchUnit::kPairs;
  int update_epochs = 10;
  double vf_coef = 0.5;
  std::optional<double> target_kl = 1.0;
  std::optional<double> max_grad_norm;
  int logprob_batch_size = 10000;  // unused since issue 10: old log-probs go in minibatch-sized groups (docs/TRAINER.md)
  bool bootstrap_truncated = false;  // false: DPPO's done = terminated | truncated

  // model.*
  double gamma_denoising = 0.95;
  double clip_ploss_coef = 0.1, clip_ploss_coef_base = 0.1, clip_ploss_coef_rate = 1.0;
  float randn_clip_value = 3.0f;
  float min_sampling_denoising_std = 0.1f;
  float min_logprob_denoising_std = 0.1f;
  nn::NetworkConfig critic{{256, 256, 256}, 16, Activation::kMish, true};  // model.critic.*

  // dia.* The fields shared by both recipes are read from the authors' key names under
  // dia.recipe authors (in brackets) and from v2's under v2 (finetune_config.cpp).
  DiaRecipe recipe = DiaRecipe::kAuthors;
  double alpha = 0.5;
  double lambda_in = 0.95;
  double q_lr = 3e-4, q_weight_decay = 0;  // [critic_q_lr; train.critic_weight_decay]
  int q_heads = 2;                         // [critic_q.n_heads]
  double q_tau = 1.0;                      // [target_ema_rate]
  // The authors' recipe only (SPEC 6.1, 6.2 revised).
  int q_minibatch_size = 1024;         // decisions per Q minibatch, the last partial one kept
  double q_scale_reward_factor = 1.0;  // Q's TD target uses factor * raw chunk reward
  QAggregation q_aggregation = QAggregation::kMean;
  int vk_minibatch_size = 1024;        // [v_inner_minibatch_size] decisions, x (K_ft + 1) positions
  // SPEC 6.1 (revised): Polyak after every gradient step, hundreds of steps per head per
  // iteration. The defaults were chosen by the Q-default sweep (docs/FINETUNE.md).
  QTargetUpdate q_target_update = QTargetUpdate::kStep;
  QTarget q_target = QTarget::kGaeReturn;
  int q_batch_size = 64;         // decisions per Q minibatch (v2)
  int q_update_epochs = 20;      // both recipes; v2's configs say 50
  int q_replay_iterations = 1;   // iterations of decisions the Q heads fit (1 = this one only)
  nn::NetworkConfig q_network{{256, 256, 256}, 16, Activation::kMish, true};
  double vk_lr = 1e-3, vk_weight_decay = 0;  // [v_inner_lr; train.critic_weight_decay]
  int vk_update_epochs = 10;                  // [v_inner_update_epochs]
  nn::NetworkConfig vk_network{{256, 256, 256}, 32, Activation::kMish, true};
  bool flat_gae = false;
  InnerTarget inner_target = InnerTarget::kQ;
  InnerDeltas inner_deltas = InnerDeltas::kTd;
  bool scale_match = true;

  // Derived.
  // Decisions per PPO minibatch under the decisions and samples units (whole decisions).
  int decisions_per_minibatch() const;
  // (decision, step) columns per PPO minibatch in every unit, capped at the iteration's.
  int columns_per_minibatch() const;
  bool pairs() const { return batch_size_unit == BatchUnit::kPairs; }
  bool uses_dia_critics() const { return method == Method::kDia; }
  bool authors() const { return recipe == DiaRecipe::kAuthors; }
};

// Reads every key (typed, ranged), ignores DPPO's bookkeeping blocks, then
// cfg.check_all_used(). Throws config::ConfigError naming the key.
FinetuneConfig load_finetune_config(config::Config& cfg);

// Whether c names a key only dia.recipe v2 reads (a run directory's config.yaml from before
// dia.recipe existed records them all; Finetuner::resume reads such a file as v2).
bool names_v2_only_keys(const config::Config& c);

}  // namespace dia::finetune
