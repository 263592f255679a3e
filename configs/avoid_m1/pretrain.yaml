# Behaviour-cloning pre-training for Avoid M1: `dia pretrain --config configs/avoid_m1/pretrain.yaml`.
# Values are DPPO's cfg/d3il/pretrain/avoid_m1/pre_diffusion_mlp.yaml and the paper's table
# "Training hyperparameters" (actor [512]^3, time embedding 16, K 20, Ta 4), under DPPO's key
# names. Demonstrations: `dia demos --task avoid --variant m1 --out data/avoid_m1.hdf5`, DPPO's
# set size (8 demonstrations, 4 per route; docs/DATASETS.md), or D3IL's human data through
# `dia import-d3il DIR --variant m1 --out data/avoid_m1.hdf5`. On 8 demonstrations (about
# 600 steps, ~38 minibatches of 16 per epoch) DPPO trains 5000 epochs: ~190k optimiser steps.
# EMA (SPEC 3): copied every 10th minibatch until epoch 20, then decay 0.995 every 10th.
# For a quicker policy override, e.g.
#   dia pretrain --config configs/avoid_m1/pretrain.yaml train.n_epochs=1000 train.lr_scheduler.first_cycle_steps=1000
name: avoid_m1_pre_diffusion_mlp_ta4_td20
logdir: runs/avoid_m1/pretrain
train_dataset_path: data/avoid_m1.hdf5

seed: 42
env: avoid
mode: d56_r12 # M1: desired modes 5 and 6, required modes 1 and 2
obs_dim: 4
action_dim: 2
transition_dim: 2
denoising_steps: 20
horizon_steps: 4
act_steps: 4
cond_steps: 1

train:
  n_epochs: 5000
  batch_size: 16
  learning_rate: 1e-4
  weight_decay: 1e-6
  lr_scheduler:
    first_cycle_steps: 5000
    warmup_steps: 100
    min_lr: 1e-5
  epoch_start_ema: 20
  update_ema_freq: 10
  save_model_freq: 500

model:
  predict_epsilon: true
  denoised_clip_value: 1.0
  network:
    time_dim: 16
    mlp_dims: [512, 512, 512]
    activation_type: ReLU
    residual_style: true

ema:
  decay: 0.995

train_dataset:
  obs_keys: [state]
