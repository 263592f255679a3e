# Behaviour-cloning pre-training for Kitchen Mixed:
#   dia demos --task kitchen --variant mixed --out data/kitchen_mixed.hdf5
#   dia pretrain --config configs/kitchen_mixed/pretrain.yaml
# The paper's table "Training hyperparameters" gives the network (Kitchen column: actor [256]^3,
# time embedding 16, K 20, Ta 4, To 1) and nothing of the pre-training itself; the rest is DPPO's
# own Kitchen pre-training (cfg/gym/pretrain/kitchen-mixed-v0/pre_diffusion_mlp.yaml, v0.7): 3000
# epochs, batch 256, lr 1e-3 on one cosine cycle to 1e-4, weight decay 1e-6, DPPO's EMA defaults.
# One difference: DPPO's DiffusionMLP there encodes the observation with cond_mlp_dims [128, 32]
# first; dia's trainer has no trainable observation encoder, so the observation enters the MLP
# directly, as in every other dia config (docs/results/kitchen.md, "Where this study differs").
# The env is "kitchen_mixed" (targets microwave, kettle, bottom burner, light switch).
# obs 29 = gripper (5), element joints (12), goal (12); action 4 (models/README.md "Kitchen").
# 3000 epochs take ~2 h on one core; for a quick policy override, e.g.
#   dia pretrain --config configs/kitchen_mixed/pretrain.yaml train.n_epochs=300 train.lr_scheduler.first_cycle_steps=300
name: kitchen_mixed_pre_diffusion_mlp_ta4_td20
logdir: runs/kitchen_mixed/pretrain
train_dataset_path: data/kitchen_mixed.hdf5

seed: 42
env: kitchen_mixed
obs_dim: 29
action_dim: 4
transition_dim: 4
denoising_steps: 20
horizon_steps: 4
act_steps: 4
cond_steps: 1

train:
  n_epochs: 3000
  batch_size: 256
  learning_rate: 1e-3
  weight_decay: 1e-6
  lr_scheduler:
    first_cycle_steps: 3000
    warmup_steps: 1
    min_lr: 1e-4
  epoch_start_ema: 20
  update_ema_freq: 10
  save_model_freq: 500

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
