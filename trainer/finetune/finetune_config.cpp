#include "trainer/finetune/finetune_config.h"

namespace dia::finetune {

using config::ConfigError;
using config::Range;

int FinetuneConfig::decisions_per_minibatch() const {
  // SPEC 5: DPPO counts decisions; the paper's table counts (decision, denoising step)
  // samples (Avoid 6250 = 625 decisions x K_ft 10).
  if (batch_size_unit == "samples") return static_cast<int>(batch_size / ft_denoising_steps);
  return static_cast<int>(batch_size);
}

namespace {
Activation parse_activation(const std::string& s) {
  return s == "ReLU" ? Activation::kReLU : Activation::kMish;
}
nn::NetworkConfig read_network(config::Config& c, const std::string& prefix,
                               const nn::NetworkConfig& def, bool has_time) {
  nn::NetworkConfig n = def;
  std::vector<int64_t> d(def.mlp_dims.begin(), def.mlp_dims.end());
  const auto dims = c.get_int_list(prefix + ".mlp_dims", d, Range::at_least(1));
  n.mlp_dims.assign(dims.begin(), dims.end());
  n.activation_type = parse_activation(c.get_string(
      prefix + ".activation_type", def.activation_type == Activation::kReLU ? "ReLU" : "Mish",
      {"Mish", "ReLU"}));
  n.residual_style = c.get_bool(prefix + ".residual_style", def.residual_style);
  if (has_time) n.time_dim = static_cast<int>(c.get_int(prefix + ".time_dim", def.time_dim, Range::at_least(4)));
  c.ignore(prefix + "._target_");
  c.ignore(prefix + ".cond_dim");
  return n;
}
}  // namespace

FinetuneConfig load_finetune_config(config::Config& c) {
  FinetuneConfig f;
  // DPPO bookkeeping that means nothing here.
  for (const char* k : {"defaults", "hydra", "_target_", "wandb", "device", "transition_dim",
                        "normalization_path", "mode", "env.save_video", "env.wrappers",
                        "env.save_full_observations", "train.force_train", "train.render",
                        "train.plotter", "model._target_", "model.network_path", "model.actor",
                        "model.device", "robomimic_env_cfg_path", "env.specific"})
    c.ignore(k);

  const std::string method = c.get_string("method", "dia", {"dia", "dppo"});
  f.method = method == "dppo" ? Method::kDppo : Method::kDia;
  f.seed = static_cast<uint64_t>(c.get_int("seed", 42, Range::at_least(0)));
  f.name = c.get_string("name", "finetune");
  f.logdir = c.get_string("logdir", "runs/" + f.name);
  f.base_policy_path = c.get_string("base_policy_path", "");
  f.bootstrap_pretrain_config = c.get_string("bootstrap.pretrain_config", "");
  f.bootstrap_demos_variant = c.get_string("bootstrap.demos_variant", "m1", {"m1", "m2", "m3"});
  f.bootstrap_demos_episodes = c.get_int("bootstrap.demos_episodes", 100, Range::at_least(1));
  if (f.base_policy_path.empty() && f.bootstrap_pretrain_config.empty())
    throw ConfigError(c.source() + ": base_policy_path is required (or bootstrap.pretrain_config)");

  f.env_name = c.get_string("env_name", "avoid");
  f.denoising_steps = static_cast<int>(c.get_int("denoising_steps", 20, Range::at_least(1)));
  f.ft_denoising_steps = static_cast<int>(c.get_int("ft_denoising_steps", 10, Range::at_least(1)));
  if (f.ft_denoising_steps > f.denoising_steps)
    throw ConfigError(c.source() + ": ft_denoising_steps must be <= denoising_steps");
  f.horizon_steps = static_cast<int>(c.get_int("horizon_steps", 4, Range::at_least(1)));
  f.act_steps = static_cast<int>(c.get_int("act_steps", f.horizon_steps, Range::closed(1, f.horizon_steps)));
  f.cond_steps = static_cast<int>(c.get_int("cond_steps", 1, Range::closed(1, 1)));
  f.obs_dim = static_cast<int>(c.get_int("obs_dim", 0, Range::at_least(0)));
  f.action_dim = static_cast<int>(c.get_int("action_dim", 0, Range::at_least(0)));

  // env.*
  f.env_name = c.get_string("env.name", f.env_name);
  f.n_envs = static_cast<int>(c.get_int("env.n_envs", 50, Range::at_least(1)));
  f.n_threads = static_cast<int>(c.get_int("env.n_threads", 2, Range::at_least(1)));
  f.train_n_threads = static_cast<int>(c.get_int("train.n_threads", 2, Range::at_least(1)));
  f.max_episode_steps = static_cast<int>(c.get_int("env.max_episode_steps", 0, Range::at_least(0)));
  f.plant = c.get_string("env.plant", f.plant, {"tracking", "stiff"});
  f.timing = c.get_string("env.timing", f.timing, {"d3il", "post"});
  f.collision_check = c.get_string("env.collision_check", f.collision_check, {"step", "substep"});
  f.reset_at_iteration = c.get_bool("env.reset_at_iteration", true);
  f.best_reward_threshold_for_success = c.get_optional_double("env.best_reward_threshold_for_success");

  // train.*
  // Required (issue 12): the run's length is never a silent default.
  f.n_train_itr = static_cast<int>(c.get_int("train.n_train_itr", std::nullopt, Range::at_least(1)));
  f.n_critic_warmup_itr = static_cast<int>(c.get_int("train.n_critic_warmup_itr", 1, Range::at_least(0)));
  f.n_steps = static_cast<int>(c.get_int("train.n_steps", 25, Range::at_least(1)));
  f.gamma = c.get_double("train.gamma", 0.99, Range::closed(0, 1));
  f.gae_lambda = c.get_double("train.gae_lambda", 0.95, Range::closed(0, 1));
  f.actor_lr = c.get_double("train.actor_lr", 1e-5, Range::at_least(0));
  f.actor_weight_decay = c.get_double("train.actor_weight_decay", 0, Range::at_least(0));
  f.actor_lr_scheduler.first_cycle_steps = c.get_int("train.actor_lr_scheduler.first_cycle_steps", 100, Range::at_least(1));
  f.actor_lr_scheduler.warmup_steps = c.get_int("train.actor_lr_scheduler.warmup_steps", 10, Range::at_least(0));
  f.actor_lr_scheduler.min_lr = c.get_double("train.actor_lr_scheduler.min_lr", f.actor_lr, Range::at_least(0));
  f.critic_lr = c.get_double("train.critic_lr", 1e-3, Range::at_least(0));
  f.critic_weight_decay = c.get_double("train.critic_weight_decay", 0, Range::at_least(0));
  f.critic_lr_scheduler.first_cycle_steps = c.get_int("train.critic_lr_scheduler.first_cycle_steps", 100, Range::at_least(1));
  f.critic_lr_scheduler.warmup_steps = c.get_int("train.critic_lr_scheduler.warmup_steps", 10, Range::at_least(0));
  f.critic_lr_scheduler.min_lr = c.get_double("train.critic_lr_scheduler.min_lr", f.critic_lr, Range::at_least(0));
  f.save_model_freq = static_cast<int>(c.get_int("train.save_model_freq", 100, Range::at_least(1)));
  f.val_freq = static_cast<int>(c.get_int("train.val_freq", 100, Range::at_least(0)));
  f.n_eval_envs = static_cast<int>(c.get_int("train.n_eval_envs", 0, Range::at_least(0)));
  f.reward_scale_running = c.get_bool("train.reward_scale_running", true);
  f.reward_scale_const = c.get_double("train.reward_scale_const", 1.0);
  f.batch_size_unit = c.get_string("train.batch_size_unit", "decisions", {"decisions", "samples"});
  f.batch_size = c.get_int("train.batch_size", 625, Range::at_least(1));
  f.update_epochs = static_cast<int>(c.get_int("train.update_epochs", 10, Range::at_least(1)));
  f.vf_coef = c.get_double("train.vf_coef", 0.5, Range::at_least(0));
  f.target_kl = c.get_optional_double("train.target_kl", Range::positive());
  f.max_grad_norm = c.get_optional_double("train.max_grad_norm", Range::positive());
  f.logprob_batch_size = static_cast<int>(c.get_int("train.logprob_batch_size", 10000, Range::at_least(1)));
  f.bootstrap_truncated = c.get_bool("train.bootstrap_truncated", false);
  c.ignore("train.ent_coef");
  c.ignore("train.use_bc_loss");
  c.ignore("train.bc_loss_coeff");

  // model.*
  f.gamma_denoising = c.get_double("model.gamma_denoising", 0.95, Range::closed(0, 1));
  f.clip_ploss_coef = c.get_double("model.clip_ploss_coef", 0.1, Range::positive());
  f.clip_ploss_coef_base = c.get_double("model.clip_ploss_coef_base", 1e-3, Range::positive());
  f.clip_ploss_coef_rate = c.get_double("model.clip_ploss_coef_rate", 3.0);
  f.randn_clip_value = static_cast<float>(c.get_double("model.randn_clip_value", 3.0, Range::positive()));
  f.min_sampling_denoising_std = static_cast<float>(c.get_double("model.min_sampling_denoising_std", 0.1, Range::at_least(0)));
  f.min_logprob_denoising_std = static_cast<float>(c.get_double("model.min_logprob_denoising_std", 0.1, Range::positive()));
  f.critic = read_network(c, "model.critic", f.critic, false);
  for (const char* k : {"model.ft_denoising_steps", "model.horizon_steps", "model.obs_dim",
                        "model.action_dim", "model.denoising_steps", "model.cond_steps"})
    c.ignore(k);  // DPPO repeats the top-level values here through ${...}

  // dia.* (SPEC 6 and the paper's hyperparameter table)
  f.alpha = c.get_double("dia.alpha", 0.5, Range::at_least(0));
  f.lambda_in = c.get_double("dia.lambda_in", 0.95, Range::closed(0, 1));
  f.q_lr = c.get_double("dia.q_lr", 3e-4, Range::at_least(0));
  f.q_weight_decay = c.get_double("dia.q_weight_decay", 0, Range::at_least(0));
  f.q_heads = static_cast<int>(c.get_int("dia.q_heads", 2, Range::closed(1, 64)));
  f.q_tau = c.get_double("dia.q_tau", 1.0, Range::closed(0, 1));
  f.q_target_update = c.get_string("dia.q_target_update", "step", {"iteration", "step"}) == "iteration"
                          ? QTargetUpdate::kIteration : QTargetUpdate::kStep;
  f.q_target = c.get_string("dia.q_target", "gae_return", {"td0", "gae_return"}) == "td0" ? QTarget::kTd0
                                                                                    : QTarget::kGaeReturn;
  f.q_batch_size = static_cast<int>(c.get_int("dia.q_batch_size", f.q_batch_size, Range::at_least(1)));
  f.q_update_epochs = static_cast<int>(c.get_int("dia.q_update_epochs", f.q_update_epochs, Range::at_least(1)));
  f.q_replay_iterations = static_cast<int>(c.get_int("dia.q_replay_iterations", 1, Range::closed(1, 1000)));
  f.q_network = read_network(c, "dia.q_network", f.critic, false);
  f.vk_lr = c.get_double("dia.vk_lr", 1e-3, Range::at_least(0));
  f.vk_weight_decay = c.get_double("dia.vk_weight_decay", 0, Range::at_least(0));
  f.vk_update_epochs = static_cast<int>(c.get_int("dia.vk_update_epochs", 10, Range::at_least(1)));
  nn::NetworkConfig vk_def = f.critic;
  vk_def.time_dim = 32;
  f.vk_network = read_network(c, "dia.vk_network", vk_def, true);
  f.flat_gae = c.get_bool("dia.flat_gae", false);
  f.inner_target = c.get_string("dia.inner_target", "q", {"q", "gae_return"}) == "q"
                       ? InnerTarget::kQ : InnerTarget::kGaeReturn;
  f.inner_deltas = c.get_string("dia.inner_deltas", "td", {"td", "gaussian"}) == "td"
                       ? InnerDeltas::kTd : InnerDeltas::kGaussian;
  f.scale_match = c.get_bool("dia.scale_match", true);

  c.check_all_used();
  if (f.decisions_per_minibatch() < 1)
    throw ConfigError(c.source() + ": train.batch_size gives less than one decision per minibatch");
  if (f.actor_lr_scheduler.warmup_steps >= f.actor_lr_scheduler.first_cycle_steps ||
      f.critic_lr_scheduler.warmup_steps >= f.critic_lr_scheduler.first_cycle_steps)
    throw ConfigError(c.source() + ": lr_scheduler.warmup_steps must be < first_cycle_steps");
  return f;
}

}  // namespace dia::finetune
