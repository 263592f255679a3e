# DIA fine-tuning on Avoid M3: `dia finetune --config configs/avoid_m3/ft_dia.yaml`.
# Layout and values: DPPO's cfg/d3il/finetune/avoid_m3/ft_ppo_diffusion_mlp.yaml with the
# paper's table "Training hyperparameters" (Avoid column) and "Training settings" (N_warm
# 2 for M3); DPPO uses the same values wherever the methods share a key.
# The base policy comes from `dia pretrain --config configs/avoid_m3/pretrain.yaml`.
method: dia
name: avoid_m3_ft_dia_ta4_td20_tdf10
logdir: runs/avoid_m3/ft_dia
base_policy_path: runs/avoid_m3/pretrain/checkpoint/final.dia

seed: 42
env_name: avoid
mode: d58_r12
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
  n_critic_warmup_itr: 2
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
  batch_size: 6250            # (decision, denoising step) pairs drawn uniformly, as DPPO's
  batch_size_unit: pairs      # current agent and the authors' (docs/FINETUNE.md, "Minibatches")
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

dia:                          # DIA as its authors run it (docs/FINETUNE.md, "DIA: the two recipes"); dia-rl/dia's train.* / model.critic_q names
  recipe: authors
  alpha: 0.5                  # train.v_inner_alpha
  lambda_in: 0.95             # train.v_inner_lambda
  critic_q_lr: 3e-4
  target_ema_rate: 1.0        # the target heads copied after each Q update
  q_update_epochs: 20
  q_minibatch_size: 1024        # decisions per Q minibatch, the last partial one kept
  q_scale_reward_factor: 1.0  # Q's TD target: factor * raw chunk reward + gamma (1 - terminated) mean_h Qtarget_h(s', a')
  q_aggregation: mean
  critic_q: {mlp_dims: [256, 256, 256], activation_type: Tanh, use_layernorm: true, residual_style: false, n_heads: 2, dropout: 0.0}
  v_inner_lr: 1e-3
  v_inner_update_epochs: 10
  v_inner_minibatch_size: 1024  # decisions, each at all K_ft + 1 chain positions
  critic_v_inner: {mlp_dims: [256, 256, 256], time_dim: 32, activation_type: Mish, use_layernorm: true, residual_style: true}
  inner_deltas: td            # noise: the authors' control (c A_in replaced by noise of its sd); gaussian: N(0,1) deltas
  scale_match: true
