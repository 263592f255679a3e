# Behaviour-cloning pre-training for Kitchen Complete:
#   dia demos --task kitchen --variant complete --out data/kitchen_complete.hdf5
#   dia pretrain --config configs/kitchen_complete/pretrain.yaml
# Values from the paper's table "Training hyperparameters" (Kitchen column: actor [256]^3,
# time embedding 16, K 20, Ta 4, To 1) under DPPO's key names; the rest (epochs, batch, lr,
# EMA, Mish) as DPPO's robomimic pre-training (configs/lift/pretrain.yaml), which the paper
# does not change for Kitchen. The env is "kitchen" (targets microwave, kettle, light switch, slide cabinet).
# obs 29 = gripper (5), element joints (12), goal (12); action 4 (models/README.md "Kitchen").
# 8000 epochs take hours on a CPU; for a quick policy override, e.g.
#   dia pretrain --config configs/kitchen_complete/pretrain.yaml train.n_epochs=300 train.lr_scheduler.first_cycle_steps=300
name: kitchen_complete_pre_diffusion_mlp_ta4_td20
logdir: runs/kitchen_complete/pretrain
train_dataset_path: data/kitchen_complete.hdf5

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
    mlp_dims: [256, 256, 256]
    activation_type: Mish
    residual_style: true

ema:
  decay: 0.995

train_dataset:
  obs_keys: [state]
