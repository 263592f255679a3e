name: kitchen_partial_pre_diffusion_mlp_ta4_td20
logdir: runs/kitchen/partial/bc
train_dataset_path: runs/kitchen/partial/demos.hdf5
seed: 42
env: kitchen
obs_dim: 29
action_dim: 4
transition_dim: 4
denoising_steps: 20
horizon_steps: 4
act_steps: 4
cond_steps: 1
train:
  n_epochs: 3000
  batch_size: 128
  learning_rate: 1e-3
  weight_decay: 1e-5
  lr_scheduler:
    first_cycle_steps: 3000
    warmup_steps: 1
    min_lr: 1e-4
  epoch_start_ema: 20
  update_ema_freq: 10
  save_model_freq: 100
  log_freq: 1
model:
  predict_epsilon: true
  denoised_clip_value: 1.0
  network:
    time_dim: 16
    mlp_dims: [256, 256, 256]
    activation_type: Mish
    residual_style: true
    use_layernorm: false
  randn_clip_value: 3
  final_action_clip_value: ~
ema:
  decay: 0.995
train_dataset:
  obs_keys: [state]
  max_n_episodes: 0
