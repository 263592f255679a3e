# The demo: a short DIA fine-tuning run on Avoid M1 that fits in a few minutes on 2 cores.
# With no base_policy_path it first generates scripted M1 demonstrations and pre-trains a
# small BC policy (configs/demo/pretrain.yaml), then fine-tunes it with DIA. Smaller than
# the paper's configuration (configs/avoid_m1/ft_dia.yaml) in the policy (K 10, K_ft 5,
# [128]^3), the critics ([64]^3), the number of iterations (25) and epochs (5), and with a
# 5x larger actor learning rate so that 25 iterations show learning; the algorithm and
# every other setting are the paper's. About a minute on 2 cores.
method: dia
name: demo_avoid_m1_ft_dia
logdir: runs/demo
bootstrap:
  pretrain_config: configs/demo/pretrain.yaml
  demos_variant: m1
  demos_episodes: 60

seed: 1                       # seed 42 gains less (BC -1.80 -> 2.53 after 25 iterations); docs/FINETUNE.md
env_name: avoid
obs_dim: 4
action_dim: 2
denoising_steps: 10
ft_denoising_steps: 5
cond_steps: 1
horizon_steps: 4
act_steps: 4

env:
  n_envs: 50
  n_threads: 2
  max_episode_steps: 100
  reset_at_iteration: true
  best_reward_threshold_for_success: 2

train:
  n_train_itr: 25
  n_critic_warmup_itr: 1
  n_steps: 25
  gamma: 0.99
  actor_lr: 5e-5
  actor_lr_scheduler: {first_cycle_steps: 100, warmup_steps: 2, min_lr: 1e-5}
  critic_lr: 1e-3
  critic_lr_scheduler: {first_cycle_steps: 100, warmup_steps: 2, min_lr: 1e-3}
  save_model_freq: 10
  val_freq: 10
  reward_scale_running: true
  gae_lambda: 0.95
  batch_size: 6250           # (decision, denoising step) pairs drawn uniformly, as DPPO's (here all 1250 x K_ft 5:
  batch_size_unit: pairs      # one minibatch per epoch; docs/FINETUNE.md, "Minibatches")
  update_epochs: 5
  vf_coef: 0.5
  target_kl: 1

model:
  gamma_denoising: 0.95
  clip_ploss_coef: 0.1
  clip_ploss_coef_base: 0.1
  clip_ploss_coef_rate: 1
  min_sampling_denoising_std: 0.1
  min_logprob_denoising_std: 0.1
  critic: {mlp_dims: [64, 64, 64], activation_type: Mish, residual_style: true}

dia:                          # DIA as its authors run it (docs/FINETUNE.md, "DIA: the two recipes"); dia-rl/dia's train.* / model.critic_q names
  recipe: authors
  alpha: 0.5                  # train.v_inner_alpha
  lambda_in: 0.95             # train.v_inner_lambda
  critic_q_lr: 3e-4
  target_ema_rate: 1.0        # the target heads copied after each Q update
  q_update_epochs: 20
  q_minibatch_size: 128       # decisions per Q minibatch, the last partial one kept (the authors: 1024;
                              # 128 gives the small demo critics ~200 steps per iteration)
  q_scale_reward_factor: 1.0  # Q's TD target: factor * raw chunk reward + gamma (1 - terminated) mean_h Qtarget_h(s', a')
  q_aggregation: mean
  critic_q: {mlp_dims: [64, 64, 64], activation_type: Tanh, use_layernorm: true, residual_style: false, n_heads: 2, dropout: 0.0}
  v_inner_lr: 1e-3
  v_inner_update_epochs: 10
  v_inner_minibatch_size: 128 # decisions, each at all K_ft + 1 chain positions (the authors: 1024)
  critic_v_inner: {mlp_dims: [64, 64, 64], time_dim: 32, activation_type: Mish, use_layernorm: true, residual_style: true}
  inner_deltas: td            # noise: the authors' control (c A_in replaced by noise of its sd); gaussian: N(0,1) deltas
  scale_match: true
