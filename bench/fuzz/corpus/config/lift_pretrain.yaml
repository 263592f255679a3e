# Behaviour-cloning pre-training for Lift: `dia pretrain --config configs/lift/pretrain.yaml`.
# Values are DPPO's cfg/robomimic/pretrain/lift/pre_diffusion_mlp.yaml and the paper's table
# "Training hyperparameters" (actor [512]^3 Mish, time embedding 16, K 20, Ta 4), under DPPO's
# key names. Demonstrations: `dia demos --task lift --out data/lift.hdf5` (docs/DATASETS.md).
# DPPO's 8000 epochs take hours on a CPU; for a quick policy override, e.g.
#   dia pretrain --config configs/lift/pretrain.yaml train.n_epochs=300 train.lr_scheduler.first_cycle_steps=300
name: lift_pre_diffusion_mlp_ta4_td20
logdir: runs/lift/pretrain
train_dataset_path: data/lift.hdf5

seed: 42
env: lift
obs_dim: 19
action_dim: 7
transition_dim: 7
denoising_steps: 20
horizon_steps: 4
act_steps: 4
cond_steps: 1

train:
  n_epochs: 8000
  batch_size: 256
  learning_rate: 1e-4
  weight_decay: 1e-6
  lr_scheduler:
    first_cycle_steps: 10000
    warmup_steps: 100
    min_lr: 1e-5
  epoch_start_ema: 20
  update_ema_freq: 10
  save_model_freq: 1000

model:
  predict_epsilon: true
  denoised_clip_value: 1.0
  network:
    time_dim: 16
    mlp_dims: [512, 512, 512]
    activation_type: Mish
    residual_style: true

ema:
  decay: 0.995

train_dataset:
  obs_keys: [state]
