# examples/train_c: a toy DIA run on the C point environment of train_point.c (8 envs x
# 10 decisions x 3 iterations; K 10 / K_ft 5, [32]^3 critics): plumbing only, too small to
# show learning (README.md here). Scale it up for real use:
# configs/avoid_m1/ft_dia.yaml is the paper's configuration for Avoid.
method: dia
name: point
seed: 1
env_name: point
denoising_steps: 10
ft_denoising_steps: 5
horizon_steps: 4
act_steps: 4
env: {reset_at_iteration: true, best_reward_threshold_for_success: 0.2}
train:
  n_train_itr: 3
  n_steps: 10
  n_threads: 1
  save_model_freq: 1
  batch_size: 200
  update_epochs: 2
  actor_lr: 1e-4
  actor_lr_scheduler: {first_cycle_steps: 100, warmup_steps: 1, min_lr: 1e-5}
  critic_lr_scheduler: {first_cycle_steps: 100, warmup_steps: 1, min_lr: 1e-3}
model:
  critic: {mlp_dims: [32, 32, 32]}
dia:
  q_minibatch_size: 40
  q_update_epochs: 2
  v_inner_update_epochs: 2
  v_inner_minibatch_size: 40
  critic_q: {mlp_dims: [32, 32, 32]}
  critic_v_inner: {mlp_dims: [32, 32, 32], time_dim: 16}
