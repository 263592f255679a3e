# DIA fine-tuning on Avoid M1: `dia finetune --config configs/avoid_m1/ft_dia.yaml`.
# Layout and values: DPPO's cfg/d3il/finetune/avoid_m1/ft_ppo_diffusion_mlp.yaml with the
# paper's table "Training hyperparameters" (Avoid column) and "Training settings" (N_warm
# 1); DPPO uses the same values wherever the methods share a key.
# The base policy comes from `dia pretrain --config configs/avoid_m1/pretrain.yaml`.
method: dia
name: avoid_m1_ft_dia_ta4_td20_tdf10
logdir: runs/avoid_m1/ft_dia
base_policy_path: runs/avoid_m1/pretrain/checkpoint/final.dia

seed: 42
env_name: avoid
mode: d56_r12
obs_dim: 4
action_dim: 2
transition_dim: 2
denoising_steps: 20
ft_denoising_steps: 10
cond_steps: 1
horizon_steps: 4
act_steps: 4

env:
  n_envs: 50
  name: avoid
  n_threads: 2
  max_episode_steps: 100
  reset_at_iteration: true
  plant: tracking             # ours: D3IL's lagging tracking plant (models/README.md); stiff = session-1 servo
  timing: d3il                # ours: obs and reward of the pre-step state, as D3IL's wrapper; post = after
  collision_check: step       # ours: at step boundaries, as D3IL; substep = every 1 ms substep
  best_reward_threshold_for_success: 2

train:
  n_train_itr: 51
  n_critic_warmup_itr: 1
  n_steps: 25                 # decisions per env per iteration = 100 env steps / act_steps 4
  gamma: 0.99
  actor_lr: 1e-5
  actor_weight_decay: 0
  actor_lr_scheduler:
    first_cycle_steps: 100
    warmup_steps: 10
    min_lr: 1e-5
  critic_lr: 1e-3
  critic_weight_decay: 0
  critic_lr_scheduler:
    first_cycle_steps: 100
    warmup_steps: 10
    min_lr: 1e-3
  save_model_freq: 10
  val_freq: 10                # deterministic evaluation every 10 iterations (DPPO: 100, none)
  reward_scale_running: true
  reward_scale_const: 1.0
  gae_lambda: 0.95
  batch_size: 6250            # the paper's table counts (decision, denoising step) samples:
  batch_size_unit: samples    # 6250 / K_ft 10 = 625 decisions = DPPO's n_steps * n_envs / 2
  update_epochs: 10
  vf_coef: 0.5
  target_kl: 1

model:
  gamma_denoising: 0.95
  clip_ploss_coef: 0.1
  clip_ploss_coef_base: 0.1
  clip_ploss_coef_rate: 1
  randn_clip_value: 3
  min_sampling_denoising_std: 0.1
  min_logprob_denoising_std: 0.1
  critic:
    mlp_dims: [256, 256, 256]
    activation_type: Mish
    residual_style: true

dia:                          # SPEC 6; ignored by method: dppo except as documentation
  alpha: 0.5
  lambda_in: 0.95
  q_lr: 3e-4
  q_heads: 2
  q_tau: 1.0
  q_target_update: step       # SPEC 6.1 (revised): Polyak with q_tau after every Q gradient step; iteration = the first SPEC (ablation)
  q_target: gae_return        # the outer TD(lambda) return R_t; td0: r + gamma Qbar_target(s', a') (docs/FINETUNE.md sweep)
  q_batch_size: 64            # decisions per Q minibatch (its own, not the PPO minibatch)
  q_update_epochs: 50         # ~950 gradient steps per head per iteration on Avoid's 1250 decisions
  q_replay_iterations: 1      # 1 = this iteration's decisions only
  q_network: {mlp_dims: [256, 256, 256], activation_type: Mish, residual_style: true}
  vk_lr: 1e-3
  vk_update_epochs: 10
  vk_network: {mlp_dims: [256, 256, 256], time_dim: 32, activation_type: Mish, residual_style: true}
  flat_gae: false
  inner_target: q             # ablation: gae_return
  inner_deltas: td            # ablation: gaussian
  scale_match: true
