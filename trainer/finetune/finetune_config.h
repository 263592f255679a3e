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
enum class InnerTarget { kQ, kGaeReturn };      // dia.inner_target: q | gae_return
enum class InnerDeltas { kTd, kGaussian };      // dia.inner_deltas: td | gaussian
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
  int val_freq = 100;          // deterministic evaluation every val_freq iterations (0 = never)
  int n_eval_envs = 0;         // train.n_eval_envs (ours): 0 = n_envs
  bool reward_scale_running = true;
  double reward_scale_const = 1.0;
  int64_t batch_size = 625;    // in train.batch_size_unit
  std::string batch_size_unit = "decisions";  // decisions (DPPO) | samples (paper's table)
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

  // dia.*
  double alpha = 0.5;
  double lambda_in = 0.95;
  double q_lr = 3e-4, q_weight_decay = 0;
  int q_heads = 2;
  double q_tau = 1.0;
  // SPEC 6.1 (revised): Polyak after every gradient step, hundreds of steps per head per
  // iteration. The defaults were chosen by the Q-default sweep (docs/FINETUNE.md).
  QTargetUpdate q_target_update = QTargetUpdate::kStep;
  QTarget q_target = QTarget::kGaeReturn;
  int q_batch_size = 64;         // decisions per Q minibatch
  int q_update_epochs = 50;
  int q_replay_iterations = 1;   // iterations of decisions the Q heads fit (1 = this one only)
  nn::NetworkConfig q_network{{256, 256, 256}, 16, Activation::kMish, true};
  double vk_lr = 1e-3, vk_weight_decay = 0;
  int vk_update_epochs = 10;
  nn::NetworkConfig vk_network{{256, 256, 256}, 32, Activation::kMish, true};
  bool flat_gae = false;
  InnerTarget inner_target = InnerTarget::kQ;
  InnerDeltas inner_deltas = InnerDeltas::kTd;
  bool scale_match = true;

  // Derived.
  int decisions_per_minibatch() const;
  bool uses_dia_critics() const { return method == Method::kDia; }
};

// Reads every key (typed, ranged), ignores DPPO's bookkeeping blocks, then
// cfg.check_all_used(). Throws config::ConfigError naming the key.
FinetuneConfig load_finetune_config(config::Config& cfg);

}  // namespace dia::finetune
