// Set-up and one fine-tuning iteration (SPEC 5, 6): iterate() reads as the paper's
// algorithm; each stage is a member below or a file of its own (ppo_update, q_update,
// vk_update, advantages). The trainer's other parts: trainer/finetune/finetuner_impl.h.
#include "trainer/finetune/finetuner_impl.h"

namespace dia::finetune {

void Finetuner::Impl::init(FinetuneConfig c, PolicyModel base, std::string text,
                           const CriticWeights* saved) {
  cfg = std::move(c);
  config_text = std::move(text);
  model = std::move(base);
  // A base policy converted to bf16 (dia convert) is trained and written in float32: its
  // weights are already the widened values, and updates make them non-bf16 at once.
  checkpoint::convert_to_fp32(&model);
  // The trainer normalises observations with SPEC 1's clipped map; an imported DPPO policy's
  // unclipped +1e-6 variant would make its updates see other inputs than its rollouts.
  if (model.normalization.obs_scaling != ObsScaling::kMinMaxClip)
    throw std::runtime_error("the checkpoint's obs_scaling is DPPO's (+1e-6, no clip; dia import-dppo): "
                             "fine-tuning supports SPEC 1's clipped min-max map only");
  // Shapes come from the checkpoint; the config must agree where it states them.
  const Dimensions& d = model.dims;
  if (model.ddpm.denoising_steps != cfg.denoising_steps)
    throw std::runtime_error("denoising_steps " + std::to_string(cfg.denoising_steps) +
                             " does not match the checkpoint's K = " + std::to_string(model.ddpm.denoising_steps));
  if ((cfg.obs_dim && cfg.obs_dim != d.obs_dim) || (cfg.action_dim && cfg.action_dim != d.action_dim) ||
      cfg.horizon_steps != d.horizon_steps || cfg.cond_steps != d.cond_steps)
    throw std::runtime_error("obs_dim/action_dim/horizon_steps/cond_steps do not match the checkpoint");
  // Fine-tuning settings of the sampler belong to this run (SPEC 3, 4).
  model.dims.act_steps = cfg.act_steps;
  model.ddpm.ft_denoising_steps = cfg.ft_denoising_steps;
  model.ddpm.min_sampling_denoising_std = cfg.min_sampling_denoising_std;
  model.ddpm.min_logprob_denoising_std = cfg.min_logprob_denoising_std;
  model.ddpm.randn_clip_value = cfg.randn_clip_value;
  model.metadata.config_text = config_text;
  coef = step_coefficients(model.ddpm);
  K = cfg.ft_denoising_steps;
  Ta = d.horizon_steps;
  Da = d.action_dim;
  A = Ta * Da;
  O = d.cond_steps * d.obs_dim;
  act_steps = cfg.act_steps;
  actor = nn::DiffusionMlp<float>::from_weights(model.actor_finetuned, A, O, nn::InputOrder::kActor);
  optim::AdamWConfig ac;
  ac.lr = cfg.actor_lr;
  ac.weight_decay = cfg.actor_weight_decay;
  actor_opt = optim::AdamW(actor.params(), ac);
  pool = std::make_unique<ChunkPool>(cfg.train_n_threads);
  // The update's minibatch of decisions, K columns each, in fixed chunks of a few thousand
  // columns (trainer/nn/replicas.h, chunks_for).
  // Under the pairs unit a minibatch is any batch_size pairs (docs/FINETUNE.md, "Minibatches").
  const int B = cfg.n_steps * cfg.n_envs;
  pair_cols = cfg.columns_per_minibatch();
  chunked_actor = std::make_unique<ChunkedActor>(
      actor, cfg.pairs() ? nn::chunks_for(pair_cols, 1) : nn::chunks_for(std::min(cfg.decisions_per_minibatch(), B), K));
  critics = Critics::create(cfg, model.dims, cfg.seed, saved);
  {
    // The critics evaluate in chunks of the widths their updates train at (one workspace
    // size each; trainer/finetune/critics.h), their Q heads on the trainer's threads.
    const bool authors_dia = cfg.uses_dia_critics() && cfg.authors();
    const int v_width = cfg.pairs() ? pair_cols : std::min(cfg.decisions_per_minibatch(), B);
    vk_positions = authors_dia || (cfg.inner_target == InnerTarget::kGaeReturn && !cfg.flat_gae) ? K + 1 : K;
    const int q_width = std::min(authors_dia ? cfg.q_minibatch_size : cfg.q_batch_size, B);
    const int vk_width = std::min(authors_dia ? cfg.vk_minibatch_size : std::max(1, pair_cols / K), B);
    critics->set_eval_widths(v_width, q_width, vk_width, vk_positions);
    critics->pool = pool.get();
  }
  auto sched = [](double max_lr, const LrSchedule& s) {
    optim::CosineWarmupConfig sc;
    sc.first_cycle_steps = s.first_cycle_steps;
    sc.warmup_steps = s.warmup_steps;
    sc.max_lr = max_lr;
    sc.min_lr = s.min_lr;
    return optim::CosineAnnealingWarmupRestarts(sc);
  };
  actor_sched = sched(cfg.actor_lr, cfg.actor_lr_scheduler);
  critic_sched = sched(cfg.critic_lr, cfg.critic_lr_scheduler);
  q_sched = sched(cfg.q_lr, cfg.critic_lr_scheduler);  // the authors' recipe (unused by v2)
  vk_sched = sched(cfg.vk_lr, cfg.critic_lr_scheduler);
  scaler = RunningRewardScaler(cfg.n_envs);  // DPPO: RunningRewardScaler(n_envs), gamma 0.99
  ppo_rng = PhiloxStream(cfg.seed, kPpoShuffle);
  q_rng = PhiloxStream(cfg.seed, kQShuffle);
  vk_rng = PhiloxStream(cfg.seed, kVkShuffle);
  gauss_rng = PhiloxStream(cfg.seed, kGaussDeltas);
  noise_rng = PhiloxStream(cfg.seed, kNoiseControl);
  denoise_discount = denoising_discount(K, cfg.gamma_denoising);
  clip_coef = clip_coefficients(K, cfg.clip_ploss_coef_base, cfg.clip_ploss_coef, cfg.clip_ploss_coef_rate);
  phase = itr >= cfg.n_train_itr ? Phase::kDone : Phase::kAct;
  if (env_source == EnvSource::kExternal) return;  // the caller's environments (dia_train.h)
  models::EnvOptions eo;
  eo.max_episode_steps = cfg.max_episode_steps;
  eo.plant = cfg.plant;
  eo.timing = cfg.timing;
  eo.collision_check = cfg.collision_check;
  eo.robot = cfg.robot;
  venv = std::make_unique<models::VecEnv>(cfg.env_name, cfg.n_envs, std::min(cfg.n_threads, cfg.n_envs), eo);
  if (venv->obs_dim() != d.obs_dim || venv->action_dim() != d.action_dim)
    throw std::runtime_error("task " + cfg.env_name + " has obs/action sizes " +
                             std::to_string(venv->obs_dim()) + "/" + std::to_string(venv->action_dim()) +
                             ", the checkpoint " + std::to_string(d.obs_dim) + "/" + std::to_string(d.action_dim));
}

// Times a stage into its metrics field and reports its begin and end to FinetuneOptions::on_stage.
struct Finetuner::Impl::StageScope {
  // The clock starts after the begin callback and stops before the end one: a callback's
  // own work (a benchmark's probe) is not the stage's. A stage that runs twice in an
  // iteration (the authors' advantages, before and after the critics) adds its times.
  StageScope(const Impl& impl, Stage st, double& seconds) : impl_(impl), st_(st), seconds_(seconds) {
    impl_.stage(st_, true);
    t0_ = Clock::now();
  }
  ~StageScope() {
    seconds_ += seconds_since(t0_);
    impl_.stage(st_, false);
  }
  const Impl& impl_;
  Stage st_;
  double& seconds_;
  Clock::time_point t0_;
};

// One iteration of SPEC 5/6, as the paper's algorithm reads (`dia finetune`).
IterationMetrics Finetuner::Impl::iterate() {
  begin_iteration();
  {
    StageScope s(*this, Stage::kEval, pending.t_eval);
    evaluate_entering(pending);  // 0. the policy as it enters this iteration (every val_freq)
  }
  {
    StageScope s(*this, Stage::kRollout, pending.t_rollout);
    rollout_builtin();  // 1. n_envs x n_steps decisions, chains recorded
  }
  return update_iteration();
}

// Stages 2-4 and the schedules, once an iteration's decisions are in.
IterationMetrics Finetuner::Impl::update_iteration() {
  IterationMetrics& m = pending;
  const bool authors_dia = critics->has_dia && cfg.authors();
  if (authors_dia) {
    // The authors' order (docs/FINETUNE.md, "DIA: the two recipes"): the outer GAE with V
    // as it is; Q fitted to this iteration's transitions and its target copied; V_k fitted
    // to the new target Q; the inner advantages from that V_k.
    {
      StageScope s(*this, Stage::kAdvantages, m.t_advantage);
      outer_advantages(m);  // 2. A_out, R_t, old log-probs
    }
    {
      StageScope s(*this, Stage::kCritics, m.t_critics);
      update_q_authors(m);  // 3. Q ensemble (TD), then V_k at every chain position
      update_vk_authors(m);
    }
    {
      StageScope s(*this, Stage::kAdvantages, m.t_advantage);
      inner_advantages_authors(m);  // 4. A_in, c, A = A_out + alpha c A_in
    }
    {
      StageScope s(*this, Stage::kUpdate, m.t_update);
      ppo_update(m);  // 5. actor (after warm-up) and V on shuffled minibatches of pairs
    }
  } else {
    {
      StageScope s(*this, Stage::kAdvantages, m.t_advantage);
      compute_advantages(m);  // 2. with every critic as it was before this iteration's updates
    }
    {
      StageScope s(*this, Stage::kUpdate, m.t_update);
      ppo_update(m);  // 3. actor (after warm-up) and V on shuffled minibatches
    }
    {
      StageScope s(*this, Stage::kCritics, m.t_critics);
      if (critics->has_dia) {  // 4. v2's DIA critics
        update_q(m);
        update_vk(m);
      }
    }
  }
  // Learning-rate schedules step once per iteration (DPPO: the actor's only after warm-up).
  if (itr >= cfg.n_critic_warmup_itr) actor_sched.step();
  critic_sched.step();
  q_sched.step();
  vk_sched.step();
  m.t_total = seconds_since(t_iter);
  return m;
}

// The iteration is in: its row, the counter, the next phase. Nothing here can fail.
void Finetuner::Impl::commit_iteration(const IterationMetrics& m) {
  rows.push_back(m);
  ++itr;
  iter_open = false;
  ro.t = 0;
  phase = itr >= cfg.n_train_itr ? Phase::kDone : Phase::kAct;
}

// metrics.csv / metrics.jsonl and, when due, the checkpoint; nothing without a run directory.
void Finetuner::Impl::write_outputs() {
  if (cfg.logdir.empty()) return;
  write_metrics();
  const bool listed = std::find(cfg.save_model_itrs.begin(), cfg.save_model_itrs.end(), itr) != cfg.save_model_itrs.end();
  if (itr % cfg.save_model_freq == 0 || itr == cfg.n_train_itr || listed) save_checkpoint();
}

void Finetuner::Impl::evaluate_entering(IterationMetrics& m) {
  if (venv && cfg.val_freq > 0 && itr % cfg.val_freq == 0) {
    const auto r = evaluate_now();
    m.eval_return = r.mean_return;
    m.eval_success = r.success_rate;
  }
}

EvalResult Finetuner::Impl::evaluate_now() const {
  EvalOptions eo;
  eo.task = cfg.env_name;
  eo.episodes = cfg.n_eval_envs > 0 ? cfg.n_eval_envs : cfg.n_envs;
  eo.n_envs = eo.episodes;
  eo.n_threads = cfg.n_threads;
  eo.deterministic = true;
  eo.seed = eval_seed(cfg.seed);  // the same start states and noise at every evaluation
  eo.max_episode_steps = cfg.max_episode_steps;
  eo.plant = cfg.plant;
  eo.timing = cfg.timing;
  eo.collision_check = cfg.collision_check;
  eo.robot = cfg.robot;
  if (cfg.best_reward_threshold_for_success) eo.success_threshold = *cfg.best_reward_threshold_for_success;
  return evaluate_policy(snapshot(), eo);
}

PolicyModel Finetuner::Impl::snapshot() const {
  PolicyModel m = model;
  m.actor_finetuned = actor.to_weights();
  m.critics = critics->to_weights();
  return m;
}

// SPEC 5 (outer GAE) and, for DIA, SPEC 6.3-6.4 (Qhat, V_k along the chains, inner GAE,
// scale matching, alpha mix). Writes cur.adv [B x K] and what the critic updates need.
void Finetuner::Impl::compute_advantages(IterationMetrics& m) {
  outer_advantages(m);
  if (!critics->has_dia) {
    repeat_over_chain_into(cur.outer.advantages, K, cur.adv);  // DPPO: A_out repeated over k
  } else {
    inner_advantages(m);
  }
  for (float a : cur.adv)
    if (!finite(a)) throw NonFiniteError("non-finite advantage at iteration " + std::to_string(itr));
}

// The old log-probs, the (scaled) rewards and SPEC 5's outer GAE with V as it is now.
void Finetuner::Impl::outer_advantages(IterationMetrics& m) {
  const RolloutBuffer& buf = cur.buf;
  const int N = cfg.n_envs, T = cfg.n_steps, B = buf.B();
  old_logprobs(buf, ws.old_lp);
  if (cfg.reward_scale_running) {
    scaler(buf.rewards, buf.firsts, T, cur.rewards);
  } else {
    cur.rewards = buf.rewards;
  }
  for (auto& r : cur.rewards) r = static_cast<float>(r * cfg.reward_scale_const);
  OuterGaeInput& gin = cur.gin;
  gin.n_steps = T;
  gin.n_envs = N;
  gin.rewards = cur.rewards;
  critics->value_of(buf.obs.data(), B, gin.values);
  critics->value_of(buf.last_obs.data(), N, gin.last_values);
  gin.terminated = buf.terminated;
  gin.truncated = buf.truncated;
  if (cfg.bootstrap_truncated) critics->value_of(buf.final_obs.data(), B, gin.truncation_values);
  outer_gae_into(gin, cfg.gamma, cfg.gae_lambda,
                 cfg.bootstrap_truncated ? TruncationMode::kBootstrapTruncated : TruncationMode::kDppo, cur.outer);
  m.adv_out_std = sample_sd(cur.outer.advantages);
}

// In groups of one minibatch, each split into the update's fixed chunks: the chunks then
// have the width they have in the update, so the actor's workspaces keep their size (no
// reallocation) and each column's log-prob is computed by the same products as in the
// update. Groups are pair_cols consecutive pairs b*K+k (under the decisions and samples
// units, whole decisions); the last group is padded to the full width by repeating its
// last pair (decision), and the padding's log-probs are dropped.
void Finetuner::Impl::old_logprobs(const RolloutBuffer& buf, std::vector<float>& out) {
  const int total = buf.B() * K, G = pair_cols;
  out.resize(static_cast<size_t>(total));
  ws.idx_pad.resize(static_cast<size_t>(G));
  for (int s = 0; s < total; s += G) {
    const int n = std::min(G, total - s);
    for (int i = 0; i < G; ++i) {
      // pairs: repeat the last pair; decisions: repeat the last decision's K pairs.
      ws.idx_pad[i] = i < n ? s + i : (cfg.pairs() ? s + n - 1 : s + n - K + i % K);
    }
    auto fill = [&](int c, StepBatch& sb) {
      const nn::Range r = pair_chunk(G, c);
      build_step_batch(buf, ws.idx_pad.data() + r.begin, r.size, sb.X, sb.XN, sb.OBS, sb.t);
    };
    chunked_actor->logprobs(*pool, lp_spec(), fill, false);
    const auto& lp = chunked_actor->new_logprobs();
    std::copy(lp.begin(), lp.begin() + n, out.begin() + s);
  }
}

nn::Range Finetuner::Impl::pair_chunk(int n_cols, int c) const {
  if (cfg.pairs()) return nn::chunk_range(n_cols, c, chunked_actor->n_chunks());
  const nn::Range r = nn::chunk_range(n_cols / K, c, chunked_actor->n_chunks());
  return nn::Range{r.begin * K, r.size * K};
}

void Finetuner::Impl::inner_advantages(IterationMetrics& m) {
  const RolloutBuffer& buf = cur.buf;
  const OuterGaeResult& outer = cur.outer;
  const int N = cfg.n_envs, T = cfg.n_steps, B = buf.B(), P = vk_positions;
  cur.actions_norm.resize(static_cast<size_t>(B) * A);  // a_t = x_K, the executed chunk normalised
  for (int b = 0; b < B; ++b) std::copy_n(buf.chain(b, K), A, cur.actions_norm.begin() + static_cast<size_t>(b) * A);
  critics->q_of(buf.obs.data(), cur.actions_norm.data(), B, false, cur.qhat);
  const QHealth health = q_health(cur.qhat, outer.returns);  // SPEC 6.1: does Qhat track R_t?
  m.q_return_corr = health.return_corr;
  m.q_sd_ratio = health.sd_ratio;
  // V_k at every chain position (k = 0..K-1), plus position K for the gae_return and flat
  // ablations where V_K is the network too.
  cur.vk_obs.resize(O, static_cast<Eigen::Index>(B) * P);
  cur.vk_x.resize(A, static_cast<Eigen::Index>(B) * P);
  cur.vk_k.resize(static_cast<size_t>(B) * P);
  for (int b = 0; b < B; ++b)
    for (int k = 0; k < P; ++k) {
      const int c = b * P + k;
      gather_obs(buf, b, cur.vk_obs.col(c).data());
      std::copy_n(buf.chain(b, k), A, cur.vk_x.col(c).data());
      cur.vk_k[c] = k;
    }
  critics->vk_of(cur.vk_obs, cur.vk_x, cur.vk_k, cur.vk_vals);
  if (cfg.flat_gae) {
    // Ablation: one GAE over the flattened chain; its advantages replace A_comb and its
    // returns train the flat value (the V_k network).
    flat_gae_into(T, N, K, cur.rewards, cur.vk_vals, cur.gin.last_values, buf.dones, cfg.gamma, cfg.gae_lambda,
                  cur.flat);
    cur.adv = cur.flat.advantages;
    cur.vk_targets = cur.flat.returns;
    return;
  }
  cur.chain_values.resize(static_cast<size_t>(B) * (K + 1));
  for (int b = 0; b < B; ++b) {
    for (int k = 0; k < K; ++k)
      cur.chain_values[static_cast<size_t>(b) * (K + 1) + k] = cur.vk_vals[static_cast<size_t>(b) * P + k];
    cur.chain_values[static_cast<size_t>(b) * (K + 1) + K] =
        (P == K + 1) ? cur.vk_vals[static_cast<size_t>(b) * P + K] : cur.qhat[b];  // V_K := Qhat
  }
  if (cfg.inner_deltas == InnerDeltas::kGaussian) {
    inner_gae_gaussian_into(B, K, cfg.lambda_in, gauss_rng, cur.a_in);
  } else {
    inner_gae_into(cur.chain_values, B, K, cfg.lambda_in, cur.a_in);
  }
  const double c = cfg.scale_match ? scale_match(outer.advantages, cur.a_in) : 1.0;
  m.adv_in_std = sample_sd(cur.a_in);
  m.c_b = c;
  m.adv_in_out_corr = inner_outer_correlation(outer.advantages, cur.a_in);
  combine_advantages_into(outer.advantages, cur.a_in, K, cfg.alpha, c, cur.adv);
  cur.vk_targets.resize(static_cast<size_t>(B) * P);
  for (int b = 0; b < B; ++b)
    for (int k = 0; k < P; ++k)
      cur.vk_targets[static_cast<size_t>(b) * P + k] = cfg.inner_target == InnerTarget::kQ ? cur.qhat[b] : outer.returns[b];
}

// SPEC 5: update_epochs over shuffled minibatches of (decision, step) pairs (or whole
// decisions: docs/FINETUNE.md, "Minibatches"); the actor's clipped policy loss from
// n_critic_warmup_itr on, V regressed on the GAE returns of the minibatch's decisions.
void Finetuner::Impl::ppo_update(IterationMetrics& m) {
  const RolloutBuffer& buf = cur.buf;
  const int B = buf.B();
  const bool actor_on = itr >= cfg.n_critic_warmup_itr;
  actor_opt.set_lr(actor_sched.lr());
  critics->value_opt.set_lr(critic_sched.lr());
  m.actor_lr = actor_sched.lr();
  m.critic_lr = critic_sched.lr();
  // The shuffled units: pairs b*K+k, or decisions.
  const int units = cfg.pairs() ? B * K : B;
  const int M = cfg.pairs() ? pair_cols : pair_cols / K;  // units per minibatch
  const int num_batch = std::max(1, units / M);  // DPPO: skip the last partial minibatch
  std::vector<int>& inds = ws.inds;
  inds.resize(units);
  std::iota(inds.begin(), inds.end(), 0);
  const LogprobSpec spec = lp_spec();
  double sum_pg = 0, sum_v = 0, sum_clip = 0, sum_ratio = 0, last_kl = 0;
  int steps = 0;
  bool stop = false;
  for (int epoch = 0; epoch < cfg.update_epochs && !stop; ++epoch) {
    shuffle_indices(inds, ppo_rng);
    for (int mb = 0; mb < num_batch && !stop; ++mb) {
      const int* idx = inds.data() + static_cast<size_t>(mb) * M;
      gather_minibatch(idx, M);     // its pairs, advantages and old log-probs
      normalize_advantages(ws.a_mb);  // SPEC 5.1
      // SPEC 5.2-5.4 over the minibatch's fixed chunks (trainer/finetune/ppo_update.h); the
      // actor's gradient only once it is trained (after warm-up).
      auto fill = [&](int c, StepBatch& sb) {
        const nn::Range r = pair_chunk(pair_cols, c);
        build_step_batch(buf, ws.pair_mb.data() + r.begin, r.size, sb.X, sb.XN, sb.OBS, sb.t);
      };
      chunked_actor->logprobs(*pool, spec, fill, actor_on);
      PolicyLossStats st;
      if (cfg.pairs()) {
        apply_denoising_discount(ws.a_mb, denoise_discount, ws.step_mb);
        st = clipped_policy_loss(ws.a_mb, chunked_actor->new_logprobs(), ws.old_mb, clip_coef, ws.step_mb,
                                 actor_on ? &ws.g : nullptr);
      } else {
        apply_denoising_discount(ws.a_mb, denoise_discount);
        st = clipped_policy_loss(ws.a_mb, chunked_actor->new_logprobs(), ws.old_mb, clip_coef, K,
                                 actor_on ? &ws.g : nullptr);
      }
      if (actor_on) chunked_actor->backward(*pool, spec, ws.g);
      // V on the minibatch's decisions: one column per pair (the authors' agent, DPPO's
      // current loss), or per decision under the decisions and samples units.
      const double vl = cfg.pairs() ? value_loss(ws.dec_mb.data(), pair_cols) : value_loss(idx, M);
      if (!finite(st.loss) || !finite(vl))
        throw NonFiniteError("non-finite loss at iteration " + std::to_string(itr) + " (policy loss " +
                             format_real(st.loss) + ", value loss " + format_real(vl) + ")");
      if (actor_on) {
        if (cfg.max_grad_norm) optim::clip_grad_norm(actor_opt.params(), *cfg.max_grad_norm);
        actor_opt.step();
      }
      critics->value.zero_grad();  // V's step on the gradient value_loss left in ws.dv
      critics->value.backward(ws.dv);
      critics->value_opt.step();
      sum_pg += st.loss;
      sum_v += vl;
      sum_clip += st.clipfrac;
      sum_ratio += st.ratio_mean;
      last_kl = st.approx_kl;
      ++steps;
      stop = cfg.target_kl && st.approx_kl > *cfg.target_kl;  // SPEC 5.5
    }
  }
  m.minibatches = steps;
  m.pg_loss = sum_pg / steps;
  m.v_loss = sum_v / steps;
  m.clipfrac = sum_clip / steps;
  m.ratio = sum_ratio / steps;
  m.approx_kl = last_kl;  // DPPO logs the last minibatch's value
  m.explained_variance = explained_variance(cur.gin.values, cur.outer.returns);
}

// The minibatch's n units idx[] as pairs b*K+k (a decision's K pairs in step order), with
// their decisions, steps, advantages and old log-probs.
void Finetuner::Impl::gather_minibatch(const int* idx, int n) {
  const int cols = cfg.pairs() ? n : n * K;
  ws.pair_mb.resize(static_cast<size_t>(cols));
  ws.dec_mb.resize(static_cast<size_t>(cols));
  ws.step_mb.resize(static_cast<size_t>(cols));
  ws.a_mb.resize(static_cast<size_t>(cols));
  ws.old_mb.resize(static_cast<size_t>(cols));
  for (int i = 0; i < cols; ++i) {
    const int p = cfg.pairs() ? idx[i] : idx[i / K] * K + i % K;
    ws.pair_mb[i] = p;
    ws.dec_mb[i] = p / K;
    ws.step_mb[i] = p % K;
    ws.a_mb[i] = cur.adv[static_cast<size_t>(p)];
    ws.old_mb[i] = ws.old_lp[static_cast<size_t>(p)];
  }
}

// V(s) on n decisions dec[] (repeats allowed, DPPO): the loss 0.5 mean((V - return)^2), and
// its gradient, weighted by vf_coef, in ws.dv for the step the caller takes once every loss
// of the minibatch is known to be finite.
double Finetuner::Impl::value_loss(const int* dec, int n) {
  ws.v_obs.resize(O, n);
  ws.dv.resize(1, n);
  for (int i = 0; i < n; ++i) gather_obs(cur.buf, dec[i], ws.v_obs.col(i).data());
  const MatF& v = critics->value.forward(ws.v_obs);
  double vl = 0;
  for (int i = 0; i < n; ++i) {
    const double diff = v(0, i) - cur.outer.returns[dec[i]];
    vl += diff * diff;
    ws.dv(0, i) = static_cast<float>(cfg.vf_coef * diff / n);
  }
  return 0.5 * vl / n;
}

// Columns for the n pairs p = b*K + k: the input latent x_k, the output latent x_{k+1},
// decision b's observation, and the DDPM time t = K-1-k.
void Finetuner::Impl::build_step_batch(const RolloutBuffer& buf, const int* pairs, int n, MatF& X,
                                       MatF& XN, MatF& OBS, std::vector<int>& t) const {
  X.resize(A, n);
  XN.resize(A, n);
  OBS.resize(O, n);
  t.resize(n);
  for (int c = 0; c < n; ++c) {
    const int b = pairs[c] / K, k = pairs[c] % K;
    std::copy(buf.chain(b, k), buf.chain(b, k) + A, X.col(c).data());
    std::copy(buf.chain(b, k + 1), buf.chain(b, k + 1) + A, XN.col(c).data());
    gather_obs(buf, b, OBS.col(c).data());
    t[c] = K - 1 - k;
  }
}

LogprobSpec Finetuner::Impl::lp_spec() const {
  LogprobSpec sp;
  sp.coef = &coef;
  sp.denoised_clip_value = model.ddpm.denoised_clip_value;
  sp.min_logprob_denoising_std = cfg.min_logprob_denoising_std;
  sp.horizon_steps = Ta;
  sp.action_dim = Da;
  sp.act_steps = act_steps;
  return sp;
}

// SPEC 6.1: the Q heads on their targets (trainer/finetune/q_update.h), this iteration's
// decisions after any replayed ones.
void Finetuner::Impl::update_q(IterationMetrics& m) {
  const RolloutBuffer& buf = cur.buf;
  const int N = cfg.n_envs, T = cfg.n_steps;
  TdData td;
  td.n_steps = T;
  td.n_envs = N;
  td.obs = buf.obs.data();
  td.actions = cur.actions_norm.data();
  td.rewards = cur.rewards.data();
  td.dones = buf.dones.data();
  td.last_values = cur.gin.last_values.data();
  td.gamma = cfg.gamma;
  td.returns = cur.outer.returns.data();
  QUpdateOptions qo;
  qo.epochs = cfg.q_update_epochs;
  qo.minibatch = cfg.q_batch_size;
  qo.target = cfg.q_target;
  qo.target_update = cfg.q_target_update;
  qo.tau = cfg.q_tau;
  // Replayed iterations first (their targets from the networks as they are now), then this one.
  cur.q_blocks.clear();
  cur.replay_last.resize(q_replay.size());
  cur.replay_returns.resize(q_replay.size());
  for (size_t i = 0; i < q_replay.size(); ++i)
    cur.q_blocks.push_back(replay_block(q_replay[i], cur.replay_last[i], cur.replay_returns[i]));
  cur.q_blocks.push_back(td);
  m.q_loss = update_q_ensemble(*critics, cur.q_blocks, qo, q_rng, itr, &ws.q);
  if (cfg.q_replay_iterations > 1) {
    QReplayItem it;
    it.n_steps = T;
    it.n_envs = N;
    it.obs = buf.obs;
    it.actions = cur.actions_norm;
    it.rewards = cur.rewards;
    it.dones = buf.dones;
    it.terminated = buf.terminated;
    it.truncated = buf.truncated;
    it.last_obs = buf.last_obs;
    if (cfg.bootstrap_truncated) it.final_obs = buf.final_obs;
    q_replay.push_back(std::move(it));
    while (static_cast<int>(q_replay.size()) > cfg.q_replay_iterations - 1) q_replay.pop_front();
  }
}

TdData Finetuner::Impl::replay_block(const QReplayItem& it, std::vector<float>& last_values,
                                     std::vector<float>& returns) {
  const int B = it.n_steps * it.n_envs;
  last_values = critics->value_of(it.last_obs.data(), it.n_envs);
  if (cfg.q_target == QTarget::kGaeReturn) {  // R_t = A_out + V(s_t) with the current V
    OuterGaeInput g;
    g.n_steps = it.n_steps;
    g.n_envs = it.n_envs;
    g.rewards = it.rewards;
    g.values = critics->value_of(it.obs.data(), B);
    g.last_values = last_values;
    g.terminated = it.terminated;
    g.truncated = it.truncated;
    if (cfg.bootstrap_truncated) g.truncation_values = critics->value_of(it.final_obs.data(), B);
    returns = outer_gae(g, cfg.gamma, cfg.gae_lambda,
                        cfg.bootstrap_truncated ? TruncationMode::kBootstrapTruncated : TruncationMode::kDppo)
                  .returns;
  }
  TdData d;
  d.n_steps = it.n_steps;
  d.n_envs = it.n_envs;
  d.obs = it.obs.data();
  d.actions = it.actions.data();
  d.rewards = it.rewards.data();
  d.dones = it.dones.data();
  d.last_values = last_values.data();
  d.returns = returns.empty() ? nullptr : returns.data();
  d.gamma = cfg.gamma;
  return d;
}

// SPEC 6.2: V_k on its targets at every chain position (trainer/finetune/vk_update.h), in
// the PPO update's minibatch size.
void Finetuner::Impl::update_vk(IterationMetrics& m) {
  VkData d;
  d.n_decisions = cur.buf.B();
  d.positions = vk_positions;
  d.obs = &cur.vk_obs;
  d.x = &cur.vk_x;
  d.targets = &cur.vk_targets;
  VkOptions vo;
  vo.epochs = cfg.vk_update_epochs;
  vo.minibatch = std::min(std::max(1, pair_cols / K), d.n_decisions);  // the PPO minibatch's decisions' worth
  vo.authors = false;
  // Every decision, in the order the PPO update's last shuffle left them (v2's sequence of
  // draws); a fresh order when that update shuffled pairs.
  if (static_cast<int>(ws.inds.size()) != d.n_decisions) {
    ws.inds.resize(static_cast<size_t>(d.n_decisions));
    std::iota(ws.inds.begin(), ws.inds.end(), 0);
  }
  m.vk_loss = update_inner_value(*critics, d, vo, ws.inds, vk_rng, itr, ws.vk);
}

}  // namespace dia::finetune
