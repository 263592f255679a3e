method: dppo
name: kitchen_complete_ft_dppo_ta4_td20_tdf10
logdir: runs/kitchen/complete/dppo_s42
base_policy_path: runs/kitchen/complete/bc/checkpoint/final.dia
seed: 42
env_name: kitchen
obs_dim: 29
action_dim: 4
transition_dim: 4
denoising_steps: 20
ft_denoising_steps: 10
cond_steps: 1
horizon_steps: 4
act_steps: 4
env:
  n_envs: 40
  name: kitchen
  n_threads: 1
  max_episode_steps: 280
  reset_at_iteration: false
  plant: tracking
  timing: d3il
  collision_check: step
  best_reward_threshold_for_success: ~
train:
  n_train_itr: 600
  n_critic_warmup_itr: 0
  n_steps: 70
  gamma: 0.99
  actor_lr: 1e-4
  actor_weight_decay: 0
  actor_lr_scheduler:
    first_cycle_steps: 1000
    warmup_steps: 10
    min_lr: 1e-4
  critic_lr: 1e-3
  critic_weight_decay: 0
  critic_lr_scheduler:
    first_cycle_steps: 1000
    warmup_steps: 10
    min_lr: 1e-3
  save_model_freq: 5
  val_freq: 10
  reward_scale_running: true
  reward_scale_const: 1.0
  gae_lambda: 0.95
  batch_size: 5600
  batch_size_unit: decisions
  update_epochs: 10
  vf_coef: 0.5
  target_kl: 1
  n_threads: 1
  n_eval_envs: 0
  max_grad_norm: ~
  logprob_batch_size: 10000
  bootstrap_truncated: false
model:
  gamma_denoising: 0.99
  clip_ploss_coef: 0.01
  clip_ploss_coef_base: 0.01
  clip_ploss_coef_rate: 3
  randn_clip_value: 3
  min_sampling_denoising_std: 0.1
  min_logprob_denoising_std: 0.1
  critic:
    mlp_dims: [256, 256, 256]
    activation_type: Mish
    residual_style: true
dia:
  alpha: 0.0
  lambda_in: 0.95
  q_lr: 3e-4
  q_heads: 10
  q_tau: 1.0
  q_update_epochs: 10
  q_network: {mlp_dims: [256, 256, 256], activation_type: Mish, residual_style: true}
  vk_lr: 1e-3
  vk_update_epochs: 10
  vk_network: {mlp_dims: [256, 256, 256], time_dim: 32, activation_type: Mish, residual_style: true}
  flat_gae: false
  inner_target: q
  inner_deltas: td
  scale_match: true
  q_weight_decay: 0
  q_target_update: step
  q_target: gae_return
  q_batch_size: 64
  q_replay_iterations: 1
  vk_weight_decay: 0
bootstrap:
  pretrain_config: ""
  demos_variant: m1
  demos_episodes: 100
