#include "trainer/finetune/finetune_config.h"

#include <algorithm>

#include "trainer/config/network_config.h"

namespace dia::finetune {

using config::ConfigError;
using config::Range;

int FinetuneConfig::decisions_per_minibatch() const {
  // SPEC 5: old DPPO counted decisions; `samples` counts (decision, denoising step) pairs
  // but draws whole decisions (Avoid 6250 = 625 decisions x K_ft 10).
  if (batch_size_unit == BatchUnit::kSamples) return static_cast<int>(batch_size / ft_denoising_steps);
  return static_cast<int>(batch_size);
}

int FinetuneConfig::columns_per_minibatch() const {
  const int64_t total = static_cast<int64_t>(n_steps) * n_envs * ft_denoising_steps;
  if (pairs()) return static_cast<int>(std::min<int64_t>(batch_size, total));
  return std::min(decisions_per_minibatch(), n_steps * n_envs) * ft_denoising_steps;
}

namespace {
using config::read_network;

const std::vector<std::string> kV2Only = {"dia.q_lr", "dia.q_weight_decay", "dia.q_heads", "dia.q_tau",
                                  "dia.q_target_update", "dia.q_target", "dia.q_batch_size",
                                  "dia.q_replay_iterations", "dia.q_network", "dia.vk_lr",
                                  "dia.vk_weight_decay", "dia.vk_update_epochs", "dia.vk_network",
                                  "dia.flat_gae"};

// The v2 keys and the authors' keys for one concept: a config of one recipe that uses the
// other's name is told which name its recipe reads.
void refuse_other_recipe(config::Config& c, DiaRecipe recipe) {
  static const std::vector<std::string> kAuthorsOnly = {"dia.critic_q_lr", "dia.critic_q", "dia.target_ema_rate",
                                       "dia.q_minibatch_size", "dia.q_scale_reward_factor",
                                       "dia.q_aggregation", "dia.v_inner_lr", "dia.v_inner_update_epochs",
                                       "dia.v_inner_minibatch_size", "dia.critic_v_inner"};
  const bool authors = recipe == DiaRecipe::kAuthors;
  for (const std::string& k : authors ? kV2Only : kAuthorsOnly)
    if (c.has(k))
      c.fail(k, std::string("belongs to dia.recipe ") + (authors ? "v2" : "authors") + "; this config runs dia.recipe " +
                    (authors ? "authors" : "v2") + " (docs/FINETUNE.md, \"DIA: the two recipes\", lists each recipe's keys)");
}

// dia.* under the authors' recipe: their names (dia-rl/dia's train.* keys and its
// model.critic_q / model.critic_v_inner blocks, gathered under dia:) and their defaults.
void read_authors(config::Config& c, FinetuneConfig& f) {
  f.q_lr = c.get_double("dia.critic_q_lr", 3e-4, Range::at_least(0));
  f.q_weight_decay = f.critic_weight_decay;  // the authors' critics share train.critic_weight_decay
  f.q_update_epochs = static_cast<int>(c.get_int("dia.q_update_epochs", 20, Range::at_least(1)));
  f.q_minibatch_size = static_cast<int>(c.get_int("dia.q_minibatch_size", 1024, Range::at_least(1)));
  f.q_tau = c.get_double("dia.target_ema_rate", 1.0, Range::closed(0, 1));
  f.q_scale_reward_factor = c.get_double("dia.q_scale_reward_factor", 1.0);
  f.q_aggregation = c.get_string("dia.q_aggregation", "mean", {"mean", "min"}) == "min" ? QAggregation::kMin
                                                                                      : QAggregation::kMean;
  f.q_network = read_network(c, "dia.critic_q", {{256, 256, 256}, 16, Activation::kTanh, false, true}, {});
  f.q_heads = static_cast<int>(c.get_int("dia.critic_q.n_heads", 2, Range::closed(1, 64)));
  if (c.get_double("dia.critic_q.dropout", 0.0) != 0.0)
    c.fail("dia.critic_q.dropout", "dropout is not implemented (the authors use 0)");
  for (const char* k : {"dia.critic_q.action_dim", "dia.critic_q.action_steps", "dia.critic_v_inner.action_dim",
                        "dia.critic_v_inner.horizon_steps"})
    c.ignore(k);  // DPPO's repetitions of the top-level sizes
  f.vk_lr = c.get_double("dia.v_inner_lr", 1e-3, Range::at_least(0));
  f.vk_weight_decay = f.critic_weight_decay;
  f.vk_update_epochs = static_cast<int>(c.get_int("dia.v_inner_update_epochs", 10, Range::at_least(1)));
  f.vk_minibatch_size = static_cast<int>(c.get_int("dia.v_inner_minibatch_size", 1024, Range::at_least(1)));
  f.vk_network = read_network(c, "dia.critic_v_inner", {{256, 256, 256}, 32, Activation::kMish, true, true},
                              {true, false});
  if (f.method == Method::kDia && f.act_steps != f.horizon_steps)
    c.fail("act_steps", "DIA's authors' recipe needs act_steps == horizon_steps (its Q takes the whole executed "
                        "chunk, act_steps * action_dim values)");
}

// dia.* under v2 (SPEC 6 v2): the keys and defaults this project used before.
void read_v2(config::Config& c, FinetuneConfig& f) {
  f.q_lr = c.get_double("dia.q_lr", 3e-4, Range::at_least(0));
  f.q_weight_decay = c.get_double("dia.q_weight_decay", 0, Range::at_least(0));
  f.q_heads = static_cast<int>(c.get_int("dia.q_heads", 2, Range::closed(1, 64)));
  f.q_tau = c.get_double("dia.q_tau", 1.0, Range::closed(0, 1));
  f.q_target_update = c.get_string("dia.q_target_update", "step", {"iteration", "step"}) == "iteration"
                          ? QTargetUpdate::kIteration : QTargetUpdate::kStep;
  f.q_target = c.get_string("dia.q_target", "gae_return", {"td0", "gae_return"}) == "td0" ? QTarget::kTd0
                                                                                    : QTarget::kGaeReturn;
  f.q_batch_size = static_cast<int>(c.get_int("dia.q_batch_size", 64, Range::at_least(1)));
  f.q_update_epochs = static_cast<int>(c.get_int("dia.q_update_epochs", 50, Range::at_least(1)));
  f.q_replay_iterations = static_cast<int>(c.get_int("dia.q_replay_iterations", 1, Range::closed(1, 1000)));
  f.q_network = read_network(c, "dia.q_network", f.critic, {});
  f.vk_lr = c.get_double("dia.vk_lr", 1e-3, Range::at_least(0));
  f.vk_weight_decay = c.get_double("dia.vk_weight_decay", 0, Range::at_least(0));
  f.vk_update_epochs = static_cast<int>(c.get_int("dia.vk_update_epochs", 10, Range::at_least(1)));
  nn::NetworkConfig vk_def = f.critic;
  vk_def.time_dim = 32;
  f.vk_network = read_network(c, "dia.vk_network", vk_def, {true, false});
  f.flat_gae = c.get_bool("dia.flat_gae", false);
}
}  // namespace

bool names_v2_only_keys(const config::Config& c) {
  return std::any_of(kV2Only.begin(), kV2Only.end(), [&](const std::string& k) { return c.has(k); });
}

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
  f.robot = c.get_string("env.robot", f.robot, {"panda", "gripper"});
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
  for (int64_t i : c.get_int_list("train.save_model_itrs", std::vector<int64_t>{}, Range::at_least(1)))
    f.save_model_itrs.push_back(static_cast<int>(i));
  f.val_freq = static_cast<int>(c.get_int("train.val_freq", 100, Range::at_least(0)));
  f.n_eval_envs = static_cast<int>(c.get_int("train.n_eval_envs", 0, Range::at_least(0)));
  f.reward_scale_running = c.get_bool("train.reward_scale_running", true);
  f.reward_scale_const = c.get_double("train.reward_scale_const", 1.0);
  {
    const std::string u = c.get_string("train.batch_size_unit", "pairs", {"pairs", "decisions", "samples"});
    f.batch_size_unit = u == "pairs" ? BatchUnit::kPairs : u == "decisions" ? BatchUnit::kDecisions : BatchUnit::kSamples;
  }
  f.batch_size = c.get_int("train.batch_size", 6250, Range::at_least(1));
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
  f.critic = read_network(c, "model.critic", f.critic, {});
  for (const char* k : {"model.ft_denoising_steps", "model.horizon_steps", "model.obs_dim",
                        "model.action_dim", "model.denoising_steps", "model.cond_steps"})
    c.ignore(k);  // DPPO repeats the top-level values here through ${...}

  // dia.* (SPEC 6 and the paper's hyperparameter table). A config without dia.recipe runs
  // the authors' recipe; a run directory's config.yaml written before the key existed is
  // read as v2 by Finetuner::resume (finetune_state.cpp).
  f.recipe = c.get_string("dia.recipe", "authors", {"authors", "v2"}) == "v2" ? DiaRecipe::kV2 : DiaRecipe::kAuthors;
  refuse_other_recipe(c, f.recipe);
  f.alpha = c.get_double("dia.alpha", 0.5, Range::at_least(0));
  f.lambda_in = c.get_double("dia.lambda_in", 0.95, Range::closed(0, 1));
  if (f.authors()) {
    read_authors(c, f);
  } else {
    read_v2(c, f);
  }
  f.inner_target = c.get_string("dia.inner_target", "q", {"q", "gae_return"}) == "q"
                       ? InnerTarget::kQ : InnerTarget::kGaeReturn;
  {
    const std::string d = c.get_string("dia.inner_deltas", "td", {"td", "gaussian", "noise"});
    f.inner_deltas = d == "td" ? InnerDeltas::kTd : d == "gaussian" ? InnerDeltas::kGaussian : InnerDeltas::kNoise;
  }
  if (f.inner_target == InnerTarget::kGaeReturn && f.authors())
    c.fail("dia.inner_target", "gae_return is a v2 ablation (dia.recipe v2); the authors' V_k always regresses "
                               "the target Q");
  if (f.inner_deltas == InnerDeltas::kNoise && !f.authors())
    c.fail("dia.inner_deltas", "noise is the authors' ablation (dia.recipe authors)");
  f.scale_match = c.get_bool("dia.scale_match", true);

  c.check_all_used();
  if (!f.pairs() && f.decisions_per_minibatch() < 1)
    throw ConfigError(c.source() + ": train.batch_size gives less than one decision per minibatch");
  if (f.actor_lr_scheduler.warmup_steps >= f.actor_lr_scheduler.first_cycle_steps ||
      f.critic_lr_scheduler.warmup_steps >= f.critic_lr_scheduler.first_cycle_steps)
    throw ConfigError(c.source() + ": lr_scheduler.warmup_steps must be < first_cycle_steps");
  return f;
}

}  // namespace dia::finetune
