# A toy DIA run on Avoid for the training-ABI tests (tests/train_abi): 4 envs x 10
# decisions x 3 iterations, 20-step episodes (each env finishes two per iteration), K 10 /
# K_ft 5, [32]^3 critics. base_policy_path and logdir come from the command line.
method: dia
name: toy_avoid
seed: 3
env_name: avoid
denoising_steps: 10
ft_denoising_steps: 5
cond_steps: 1
horizon_steps: 4
act_steps: 4
env:
  n_envs: 4
  n_threads: 1
  max_episode_steps: 20
  reset_at_iteration: true
  best_reward_threshold_for_success: 2
train:
  n_train_itr: 3
  n_critic_warmup_itr: 1
  n_steps: 10
  n_threads: 1
  actor_lr: 1e-4
  critic_lr: 1e-3
  actor_lr_scheduler: {first_cycle_steps: 100, warmup_steps: 2, min_lr: 1e-5}
  critic_lr_scheduler: {first_cycle_steps: 100, warmup_steps: 2, min_lr: 1e-3}
  save_model_freq: 1
  val_freq: 0
  batch_size: 100
  update_epochs: 2
  target_kl: 1
model:
  critic: {mlp_dims: [32, 32, 32], activation_type: Mish, residual_style: true}
dia:
  alpha: 0.5
  q_minibatch_size: 16
  q_update_epochs: 2
  v_inner_update_epochs: 2
  v_inner_minibatch_size: 20
  critic_q: {mlp_dims: [32, 32, 32], n_heads: 2}
  critic_v_inner: {mlp_dims: [32, 32, 32], time_dim: 16}
