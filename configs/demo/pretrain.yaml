# The demo's small behaviour-cloning run (configs/demo/ft_dia.yaml bootstraps it when no
# base_policy_path is given): a [128]^3 actor, K 10, on generated Avoid M1 demonstrations.
# train_dataset_path and logdir are filled in by the bootstrap.
name: demo_pretrain
logdir: runs/demo/bootstrap/pretrain
train_dataset_path: runs/demo/bootstrap/demos.hdf5

seed: 42
env: avoid
obs_dim: 4
action_dim: 2
transition_dim: 2
denoising_steps: 10
horizon_steps: 4
act_steps: 4
cond_steps: 1

train:
  n_epochs: 60
  batch_size: 128
  learning_rate: 1e-3
  weight_decay: 1e-6
  lr_scheduler:
    first_cycle_steps: 60
    warmup_steps: 2
    min_lr: 1e-4
  epoch_start_ema: 5
  update_ema_freq: 10   # optimiser steps (SPEC 3); ~32 steps per epoch here
  save_model_freq: 0

model:
  predict_epsilon: true
  denoised_clip_value: 1.0
  network:
    time_dim: 16
    mlp_dims: [128, 128, 128]
    activation_type: ReLU
    residual_style: true

ema:
  decay: 0.99           # horizon ~100 updates = ~1000 steps = ~30 of the 60 epochs

train_dataset:
  obs_keys: [state]
