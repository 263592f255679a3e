# DIA fine-tuning on Kitchen Partial: `dia finetune --config configs/kitchen_partial/ft_dia.yaml`.
# Layout: configs/lift/ft_dia.yaml. Values from the paper's tables (Kitchen column): K 20, K_ft
# 10, Ta 4, To 1, 40 envs, 70 decisions per env per iteration (280 steps), 600 iterations, no
# critic warm-up, gamma 0.99, denoising discount 0.99, clip 0.01 / 0.01 / rate 3, actor lr
# 1e-4, critic lr 1e-3, minibatch 5600 decisions, 10 update epochs, min sampling std 0.1,
# critics [256]^3, and for DIA 10 Q heads, Q lr 1e-3 (Partial's own value), V_k 10 epochs,
# alpha 0.5.
# Where the paper is silent, DPPO's own Kitchen fine-tuning config
# (cfg/gym/finetune/kitchen-*-v0/ft_ppo_diffusion_mlp.yaml): the actor lr stays at 1e-4 after
# its warm-up (min_lr 1e-4), and envs are not reset at each iteration
# (reset_at_iteration false: an episode that ends early starts the next, which carries on).
# The env "kitchen": an episode ends early once the four targets are complete (D4RL), and the
# reward counts newly completed target subtasks, so the return is "subtasks completed".
# No best_reward_threshold_for_success: success is full-task success (all four targets), the
# task's own criterion, since DPPO's chunk criterion cannot say "all four" (models/README.md "Kitchen").
method: dia
name: kitchen_partial_ft_dia_ta4_td20_tdf10
logdir: runs/kitchen_partial/ft_dia
base_policy_path: runs/kitchen_partial/pretrain/checkpoint/final.dia

seed: 42
env_name: kitchen
obs_dim: 29
action_dim: 4
transition_dim: 4
denoising_steps: 20
ft_denoising_steps: 10
cond_steps: 1
horizon_steps: 4
act_steps: 4

env:
  robot: gripper              # ours: the floating gripper these configs were studied with; panda = D4RL's arm (models/README.md)
  n_envs: 40
  name: kitchen
  n_threads: 2
  max_episode_steps: 280
  reset_at_iteration: false

train:
  n_train_itr: 600
  n_critic_warmup_itr: 0
  n_steps: 70
  gamma: 0.99
  actor_lr: 1e-4
  actor_weight_decay: 0
  actor_lr_scheduler:
    first_cycle_steps: 1000
    warmup_steps: 10
    min_lr: 1e-4
  critic_lr: 1e-3
  critic_weight_decay: 0
  critic_lr_scheduler:
    first_cycle_steps: 1000
    warmup_steps: 10
    min_lr: 1e-3
  save_model_freq: 50
  val_freq: 10
  reward_scale_running: true
  reward_scale_const: 1.0
  gae_lambda: 0.95
  batch_size: 5600            # (decision, denoising step) pairs drawn uniformly, as DPPO's
  batch_size_unit: pairs      # current agent and the authors' (docs/FINETUNE.md, "Minibatches")
  update_epochs: 10
  vf_coef: 0.5
  target_kl: 1

model:
  gamma_denoising: 0.99
  clip_ploss_coef: 0.01
  clip_ploss_coef_base: 0.01
  clip_ploss_coef_rate: 3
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
  critic_q_lr: 1e-3
  target_ema_rate: 1.0        # the target heads copied after each Q update
  q_update_epochs: 20
  q_minibatch_size: 2048        # decisions per Q minibatch, the last partial one kept
  q_scale_reward_factor: 1.0  # Q's TD target: factor * raw chunk reward + gamma (1 - terminated) mean_h Qtarget_h(s', a')
  q_aggregation: mean
  critic_q: {mlp_dims: [256, 256, 256], activation_type: Tanh, use_layernorm: true, residual_style: false, n_heads: 10, dropout: 0.0}
  v_inner_lr: 1e-3
  v_inner_update_epochs: 10
  v_inner_minibatch_size: 1024  # decisions, each at all K_ft + 1 chain positions
  critic_v_inner: {mlp_dims: [256, 256, 256], time_dim: 32, activation_type: Mish, use_layernorm: true, residual_style: true}
  inner_deltas: td            # noise: the authors' control (c A_in replaced by noise of its sd); gaussian: N(0,1) deltas
  scale_match: true
