# DPPO fine-tuning on Lift: `dia finetune --config configs/lift/ft_dppo.yaml`.
# Layout: DPPO's cfg/robomimic/finetune/lift/ft_ppo_diffusion_mlp.yaml; values from the paper's
# table "Training hyperparameters" (Lift column: 200 iterations, N_warm 2, actor lr 1e-4,
# minibatch 7500 decisions = DPPO's value, gamma 0.999, denoising discount 0.99, clip
# 0.001..0.01 rate 3). One iteration is 50 envs x 300 decisions (60,000 env steps). On the 2-core
# development machine, shared with another run, one iteration took 190 s with DPPO and 281 s with DIA
# (rollout 20-23 s, actor+V update 167-174 s, DIA's Q and V_k 77 s), so 200 iterations take 10-16 h.
method: dppo
name: lift_ft_dppo_ta4_td20_tdf10
logdir: runs/lift/ft_dppo
base_policy_path: runs/lift/pretrain/checkpoint/final.dia

seed: 42
env_name: lift
obs_dim: 19
action_dim: 7
transition_dim: 7
denoising_steps: 20
ft_denoising_steps: 10
cond_steps: 1
horizon_steps: 4
act_steps: 4

env:
  n_envs: 50
  name: lift
  n_threads: 2
  max_episode_steps: 300
  reset_at_iteration: true
  best_reward_threshold_for_success: 1

train:
  n_train_itr: 200
  n_critic_warmup_itr: 2
  n_steps: 300
  gamma: 0.999
  actor_lr: 1e-4
  actor_weight_decay: 0
  actor_lr_scheduler:
    first_cycle_steps: 1000
    warmup_steps: 10
    min_lr: 1e-5
  critic_lr: 1e-3
  critic_weight_decay: 0
  critic_lr_scheduler:
    first_cycle_steps: 1000
    warmup_steps: 10
    min_lr: 1e-3
  save_model_freq: 10
  val_freq: 10
  reward_scale_running: true
  reward_scale_const: 1.0
  gae_lambda: 0.95
  batch_size: 7500            # (decision, denoising step) pairs drawn uniformly, as DPPO's
  batch_size_unit: pairs      # current agent and the authors' (docs/FINETUNE.md, "Minibatches")
  update_epochs: 10
  vf_coef: 0.5
  target_kl: 1

model:
  gamma_denoising: 0.99
  clip_ploss_coef: 0.01
  clip_ploss_coef_base: 0.001
  clip_ploss_coef_rate: 3
  randn_clip_value: 3
  min_sampling_denoising_std: 0.1
  min_logprob_denoising_std: 0.1
  critic:
    mlp_dims: [256, 256, 256]
    activation_type: Mish
    residual_style: true
