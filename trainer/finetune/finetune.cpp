#include "trainer/finetune/finetune.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numeric>
#include <optional>
#include <sstream>

#include "models/env.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/ddpm.h"
#include "runtime/policy.h"
#include "trainer/finetune/advantages.h"
#include "trainer/finetune/chunk_pool.h"
#include "trainer/finetune/critics.h"
#include "trainer/finetune/evaluate.h"
#include "trainer/finetune/logprob.h"
#include "trainer/finetune/metrics.h"
#include "trainer/finetune/ppo_math.h"
#include "trainer/finetune/ppo_update.h"
#include "trainer/finetune/q_update.h"
#include "trainer/finetune/reward_scaler.h"
#include "trainer/finetune/run_state.h"
#include "trainer/finetune/trainer_state.h"
#include "trainer/finetune/vk_update.h"
#include "trainer/nn/ddpm_mean.h"
#include "trainer/optim/scheduler.h"

namespace fs = std::filesystem;

namespace dia::finetune {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// The trainer's RNG streams (PhiloxStream stream ids). Each purpose has its own stream so
// DIA's critics never shift the draws DPPO makes: with alpha = 0, DIA's actor update is
// DPPO's bit for bit (test FinetuneLoop.AlphaZeroIsDppo).
enum Stream : uint32_t { kPpoShuffle = 1, kQShuffle = 2, kVkShuffle = 3, kGaussDeltas = 4 };
// Session seed and env reset seeds derive from cfg.seed (docs/FINETUNE.md).
uint64_t session_seed(uint64_t seed) { return models::derive_seed(seed, 0x5e55, 0); }
uint64_t env_seed(uint64_t seed, int itr) { return models::derive_seed(seed, 0xe0e0, static_cast<uint64_t>(itr)); }
uint64_t eval_seed(uint64_t seed) { return models::derive_seed(seed, 0xe7a1, 0); }

bool finite(double x) { return std::isfinite(x); }

}  // namespace

// ---------------------------------------------------------------- the trainer

// What one iteration's rollout recorded. Decisions are time-major, b = t * n_envs + e.
struct RolloutBuffer {
  int n_steps = 0, n_envs = 0, K = 0, A = 0, O = 0;
  std::vector<float> obs;     // [B x O] normalised observation of each decision
  std::vector<float> chains;  // [B x (K+1) x A] normalised latents (SPEC 3 "the chain")
  std::vector<float> rewards;  // [B] raw chunk rewards
  std::vector<uint8_t> terminated, truncated, dones, firsts;  // [B]
  std::vector<float> final_obs;  // [B x O] finished episode's last obs (bootstrap_truncated)
  std::vector<float> last_obs;   // [N x O] obs after the last decision
  int B() const { return n_steps * n_envs; }
  const float* chain(int b, int k) const {
    return chains.data() + (static_cast<size_t>(b) * (K + 1) + k) * A;
  }
};

struct Finetuner::Impl {
  FinetuneConfig cfg;
  std::string config_text;
  PolicyModel model;  // base model; actor_finetuned and critics refreshed from the networks
  StepCoefficients coef;
  nn::DiffusionMlp<float> actor;
  optim::AdamW actor_opt;
  std::unique_ptr<Critics> critics;
  optim::CosineAnnealingWarmupRestarts actor_sched{optim::CosineWarmupConfig{}};
  optim::CosineAnnealingWarmupRestarts critic_sched{optim::CosineWarmupConfig{}};
  RunningRewardScaler scaler;
  PhiloxStream ppo_rng, q_rng, vk_rng, gauss_rng;
  uint64_t session_counter = 0;
  long long env_steps = 0;
  int itr = 0;  // next iteration to run
  std::vector<IterationMetrics> rows;
  std::string last_ckpt;
  std::optional<EvalResult> final_eval;
  std::unique_ptr<models::VecEnv> venv;
  std::vector<float> carry_obs_raw;  // env obs carried across iterations (no reset_at_iteration)
  // Which envs auto-reset on the previous iteration's last step: their episodes start this
  // iteration (DPPO: firsts_trajs[0] = done_venv when it does not reset).
  std::vector<uint8_t> carry_done;
  bool envs_started = false;
  std::deque<QReplayItem> q_replay;  // the last q_replay_iterations - 1 iterations, oldest first
  std::function<void(Stage, bool)> on_stage;  // FinetuneOptions::on_stage
  void stage(Stage st, bool begin) const {
    if (on_stage) on_stage(st, begin);
  }

  // Shapes.
  int K = 0, A = 0, O = 0, Ta = 0, Da = 0, act_steps = 0;
  std::vector<float> denoise_discount, clip_coef;

  // Threads and workspaces (issue 10): the trainer's pool (train.n_threads), the actor
  // split into fixed column chunks, and every per-minibatch buffer, sized by the first
  // minibatch and reused, so later minibatches do no heap allocation.
  std::unique_ptr<ChunkPool> pool;
  std::unique_ptr<ChunkedActor> chunked_actor;
  struct Workspace {
    std::vector<float> old_lp, a_mb, old_mb, g;
    std::vector<int> inds, idx_pad;
    MatF v_obs, dv;
    QUpdateWorkspace q;
    VkUpdateWorkspace vk;
  } ws;
  int vk_positions = 0;  // V_k's chain positions: K, or K + 1 (gae_return without flat_gae)

  // What one iteration's stages hand each other, kept across iterations (buffers reused).
  struct IterationData {
    RolloutBuffer buf;
    std::vector<float> rewards;       // [B] scaled chunk rewards
    OuterGaeInput gin;
    OuterGaeResult outer;
    std::vector<float> adv;           // [B x K]: what each (decision, step) sample carries
    // DIA only:
    std::vector<float> actions_norm;  // [B x A] a_t = x_K, the executed chunk normalised
    std::vector<float> qhat;          // [B] Qhat(s_t, a_t), pre-update
    MatF vk_obs, vk_x;                // [O | A x B*P] V_k inputs, column b * P + k
    std::vector<int> vk_k;
    std::vector<float> vk_vals, chain_values, a_in, vk_targets;
    FlatGaeResult flat;
    std::vector<TdData> q_blocks;
    std::vector<std::vector<float>> replay_last, replay_returns;
  } cur;

  EnvSource env_source = EnvSource::kBuiltin;
  using Phase = Finetuner::Phase;
  Phase phase = Phase::kAct;
  bool failed = false;          // a call failed half-way: the state is not consistent
  std::string failed_message;
  bool iter_open = false;       // begin_iteration() ran for iteration itr
  IterationMetrics pending;     // the current iteration's row, filled stage by stage
  Clock::time_point t_iter;
  // The rollout in progress (act_decision / observe_decision).
  struct Rollout {
    std::unique_ptr<Policy> policy;  // the actor as it entered the iteration
    std::unique_ptr<Session> sess;   // exploring sampler, max_batch n_envs
    int t = 0;                       // decisions observed
    std::vector<uint8_t> first_now, ep_started;
    std::vector<double> ep_ret, ep_best;
    std::vector<int> ep_first_success;
    double sum_ret = 0, sum_succ = 0, sum_tfs = 0, threshold = 0;
    int n_ep = 0, n_tfs = 0;
    Clock::time_point t0;
  } ro;

  void init(FinetuneConfig c, PolicyModel base, std::string text, const CriticWeights* saved);
  IterationMetrics iterate();
  void begin_iteration();
  void begin_rollout();
  void act_decision(const float* obs_raw, float* actions_raw);
  void observe_decision(const ChunkOutcome& o);
  void rollout_builtin();
  IterationMetrics update_iteration();
  void commit_iteration(const IterationMetrics& m);
  void write_outputs();
  void require(Phase want, const char* call) const;  // CallOrderError / TrainerFailedError
  void fail(const char* call, const std::exception* e);
  struct StageScope;
  // The stages of iterate(), in order.
  void evaluate_entering(IterationMetrics& m);
  void compute_advantages(IterationMetrics& m);
  void inner_advantages(IterationMetrics& m);
  void ppo_update(IterationMetrics& m);
  void update_q(IterationMetrics& m);
  void update_vk(IterationMetrics& m);
  // Decision b's normalised observation (O floats) to dst: the one gather of every batch.
  void gather_obs(const RolloutBuffer& buf, int b, float* dst) const {
    std::copy_n(buf.obs.data() + static_cast<size_t>(b) * O, O, dst);
  }
  TdData replay_block(const QReplayItem& it, std::vector<float>& last_values, std::vector<float>& returns);
  void old_logprobs(const RolloutBuffer& buf, std::vector<float>& out);
  void build_step_batch(const RolloutBuffer& buf, const int* idx, int M, MatF& X, MatF& XN,
                        MatF& OBS, std::vector<int>& t) const;
  LogprobSpec lp_spec() const;
  void save_checkpoint();
  std::vector<uint8_t> state_bytes() const;
  void load_state(const std::vector<uint8_t>& bytes);
  PolicyModel snapshot() const;
  EvalResult evaluate_now() const;
  void write_metrics() const;
  fs::path ckpt_dir() const { return fs::path(cfg.logdir) / "checkpoint"; }
};

void Finetuner::Impl::init(FinetuneConfig c, PolicyModel base, std::string text,
                           const CriticWeights* saved) {
  cfg = std::move(c);
  config_text = std::move(text);
  model = std::move(base);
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
  chunked_actor = std::make_unique<ChunkedActor>(actor);
  critics = Critics::create(cfg, model.dims, cfg.seed, saved);
  {
    // The critics evaluate in chunks of the widths their updates train at (one workspace
    // size each; trainer/finetune/critics.h), their Q heads on the trainer's threads.
    const int M = std::min(cfg.decisions_per_minibatch(), cfg.n_steps * cfg.n_envs);
    vk_positions = (cfg.inner_target == InnerTarget::kGaeReturn && !cfg.flat_gae) ? K + 1 : K;
    critics->set_eval_widths(M, std::min(cfg.q_batch_size, cfg.n_steps * cfg.n_envs), M, vk_positions);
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
  scaler = RunningRewardScaler(cfg.n_envs);  // DPPO: RunningRewardScaler(n_envs), gamma 0.99
  ppo_rng = PhiloxStream(cfg.seed, kPpoShuffle);
  q_rng = PhiloxStream(cfg.seed, kQShuffle);
  vk_rng = PhiloxStream(cfg.seed, kVkShuffle);
  gauss_rng = PhiloxStream(cfg.seed, kGaussDeltas);
  denoise_discount = denoising_discount(K, cfg.gamma_denoising);
  clip_coef = clip_coefficients(K, cfg.clip_ploss_coef_base, cfg.clip_ploss_coef, cfg.clip_ploss_coef_rate);
  phase = itr >= cfg.n_train_itr ? Phase::kDone : Phase::kAct;
  if (env_source == EnvSource::kExternal) return;  // the caller's environments (dia_train.h)
  models::EnvOptions eo;
  eo.max_episode_steps = cfg.max_episode_steps;
  eo.plant = cfg.plant;
  eo.timing = cfg.timing;
  eo.collision_check = cfg.collision_check;
  venv = std::make_unique<models::VecEnv>(cfg.env_name, cfg.n_envs, std::min(cfg.n_threads, cfg.n_envs), eo);
  if (venv->obs_dim() != d.obs_dim || venv->action_dim() != d.action_dim)
    throw std::runtime_error("task " + cfg.env_name + " has obs/action sizes " +
                             std::to_string(venv->obs_dim()) + "/" + std::to_string(venv->action_dim()) +
                             ", the checkpoint " + std::to_string(d.obs_dim) + "/" + std::to_string(d.action_dim));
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
  if (cfg.best_reward_threshold_for_success) eo.success_threshold = *cfg.best_reward_threshold_for_success;
  return evaluate_policy(snapshot(), eo);
}

PolicyModel Finetuner::Impl::snapshot() const {
  PolicyModel m = model;
  m.actor_finetuned = actor.to_weights();
  m.critics = critics->to_weights();
  return m;
}

// 1. Rollout (SPEC 5 "Rollout"): the runtime's exploring sampler, chains recorded. One
// decision is act_decision() then observe_decision(); `dia finetune` (rollout_builtin)
// and the training C ABI (include/dia_train.h) both go through them.

// What every iteration starts with: its metrics row (eval columns NaN until evaluated).
void Finetuner::Impl::begin_iteration() {
  t_iter = Clock::now();
  pending = IterationMetrics{};
  IterationMetrics& m = pending;
  m.itr = itr;
  m.eval_return = m.eval_success = kNaN;
  m.adv_in_std = m.c_b = m.adv_in_out_corr = m.q_loss = m.vk_loss = kNaN;
  m.q_return_corr = m.q_sd_ratio = kNaN;
  iter_open = true;
}

// The rollout's policy and session (from the actor as it is now), buffers and episode
// bookkeeping. Only episodes that start and end inside this iteration count (DPPO's
// firsts_trajs logic).
void Finetuner::Impl::begin_rollout() {
  const int N = cfg.n_envs, B = cfg.n_steps * N;
  RolloutBuffer& buf = cur.buf;
  buf.n_steps = cfg.n_steps;
  buf.n_envs = N;
  buf.K = K;
  buf.A = A;
  buf.O = O;
  buf.obs.resize(static_cast<size_t>(B) * O);
  buf.chains.resize(static_cast<size_t>(B) * (K + 1) * A);
  buf.rewards.resize(B);
  buf.terminated.resize(B);
  buf.truncated.resize(B);
  buf.dones.resize(B);
  buf.firsts.assign(B, 0);
  buf.final_obs.resize(static_cast<size_t>(B) * O);
  buf.last_obs.resize(static_cast<size_t>(N) * O);

  std::string err;
  ro.policy = Policy::create(snapshot(), &err);
  if (!ro.policy) throw std::runtime_error("cannot build the rollout policy: " + err);
  SessionOptions so;
  so.seed = session_seed(cfg.seed);
  so.deterministic = false;  // exploring sampling (SPEC 3)
  so.max_batch = N;
  ro.sess = std::make_unique<Session>(*ro.policy, so);
  ro.sess->set_counter(session_counter);

  ro.first_now.assign(N, 0);
  if (cfg.reset_at_iteration || !envs_started) {
    std::fill(ro.first_now.begin(), ro.first_now.end(), 1);  // every env starts an episode
    envs_started = true;
  } else {
    ro.first_now = carry_done;
  }
  ro.ep_ret.assign(N, 0.0);
  ro.ep_best.assign(N, -std::numeric_limits<double>::infinity());
  ro.ep_first_success.assign(N, -1);
  ro.ep_started = ro.first_now;
  ro.sum_ret = ro.sum_succ = ro.sum_tfs = 0;
  ro.n_ep = ro.n_tfs = 0;
  ro.threshold = cfg.best_reward_threshold_for_success.value_or(
      venv ? venv->best_reward_threshold_for_success() : kNaN);
  ro.t = 0;
  ro.t0 = Clock::now();
}

void Finetuner::Impl::act_decision(const float* obs_raw, float* actions_raw) {
  if (!iter_open) begin_iteration();
  if (!ro.sess) begin_rollout();  // the iteration's first decision
  const int N = cfg.n_envs;
  RolloutBuffer& buf = cur.buf;
  const size_t b0 = static_cast<size_t>(ro.t) * N;
  const char* msg = nullptr;
  if (ro.sess->act_batch(N, obs_raw, actions_raw, buf.chains.data() + b0 * (K + 1) * A, &msg) != Status::kOk)
    throw std::runtime_error(std::string("rollout act_batch failed: ") + (msg ? msg : "?"));
  ro.policy->normalize_obs(N, obs_raw, buf.obs.data() + b0 * O);
  for (int e = 0; e < N; ++e) buf.firsts[b0 + e] = ro.first_now[e];
  phase = Phase::kObserve;
}

void Finetuner::Impl::observe_decision(const ChunkOutcome& o) {
  const int N = cfg.n_envs;
  RolloutBuffer& buf = cur.buf;
  const size_t b0 = static_cast<size_t>(ro.t) * N;
  ro.policy->normalize_obs(N, o.final_obs ? o.final_obs : o.next_obs, buf.final_obs.data() + b0 * O);
  for (int e = 0; e < N; ++e) {
    const size_t b = b0 + e;
    const bool term = o.terminated[e] != 0, trunc = o.truncated[e] != 0, done = term || trunc;
    buf.rewards[b] = static_cast<float>(o.reward[e]);
    buf.terminated[b] = term;
    buf.truncated[b] = trunc;
    buf.dones[b] = done;
    env_steps += o.steps_executed ? o.steps_executed[e] : act_steps;
    ro.ep_ret[e] += o.reward[e];
    ro.ep_best[e] = std::max(ro.ep_best[e], o.reward[e] / act_steps);
    if (o.success_step && o.success_step[e] >= 0 && ro.ep_first_success[e] < 0)
      ro.ep_first_success[e] = o.success_step[e];
    ro.first_now[e] = done;
    if (done) {
      if (ro.ep_started[e]) {
        ro.sum_ret += ro.ep_ret[e];
        const bool ok = ro.ep_best[e] >= ro.threshold;
        ro.sum_succ += ok;
        if (ok && ro.ep_first_success[e] >= 0) {
          ro.sum_tfs += ro.ep_first_success[e];
          ++ro.n_tfs;
        }
        ++ro.n_ep;
      }
      ro.ep_ret[e] = 0;
      ro.ep_best[e] = -std::numeric_limits<double>::infinity();
      ro.ep_first_success[e] = -1;
      ro.ep_started[e] = 1;
    }
  }
  phase = Phase::kAct;
  if (++ro.t < cfg.n_steps) return;
  // The rollout is complete: what the next iteration and the advantages need.
  session_counter = ro.sess->counter();
  carry_obs_raw.assign(o.next_obs, o.next_obs + static_cast<size_t>(N) * O);
  carry_done = ro.first_now;
  ro.policy->normalize_obs(N, o.next_obs, buf.last_obs.data());
  ro.sess.reset();
  ro.policy.reset();
  IterationMetrics& m = pending;
  m.env_steps = env_steps;
  m.train_episodes = ro.n_ep;
  m.train_return = ro.n_ep ? ro.sum_ret / ro.n_ep : kNaN;
  m.train_success = ro.n_ep && !std::isnan(ro.threshold) ? ro.sum_succ / ro.n_ep : kNaN;
  m.train_time_to_success = ro.n_tfs ? ro.sum_tfs / ro.n_tfs : kNaN;
  m.t_rollout = seconds_since(ro.t0);
  phase = Phase::kUpdate;
}

// `dia finetune`'s rollout: the built-in VecEnv stepped between act_decision and
// observe_decision.
void Finetuner::Impl::rollout_builtin() {
  const int N = cfg.n_envs;
  const bool fresh = cfg.reset_at_iteration || !envs_started;
  std::vector<float> obs_raw = fresh ? venv->reset_all(env_seed(cfg.seed, itr)) : carry_obs_raw;
  std::vector<float> actions(static_cast<size_t>(N) * A), exec(static_cast<size_t>(N) * act_steps * Da);
  std::vector<int> success_step(N);
  models::ChunkResults cr;
  for (int t = 0; t < cfg.n_steps; ++t) {
    act_decision(obs_raw.data(), actions.data());
    for (int e = 0; e < N; ++e)
      std::copy(actions.begin() + static_cast<size_t>(e) * A,
                actions.begin() + static_cast<size_t>(e) * A + act_steps * Da,
                exec.begin() + static_cast<size_t>(e) * act_steps * Da);
    venv->step_chunks(exec.data(), exec.size(), act_steps, cr);
    for (int e = 0; e < N; ++e) {
      success_step[e] = -1;
      for (const auto& info : cr.infos[e])
        if (info.success) {
          success_step[e] = info.elapsed_steps;
          break;
        }
    }
    ChunkOutcome o;
    o.reward = cr.reward.data();
    o.terminated = cr.terminated.data();
    o.truncated = cr.truncated.data();
    o.next_obs = cr.obs.data();
    o.final_obs = cr.final_obs.data();
    o.steps_executed = cr.steps_executed.data();
    o.success_step = success_step.data();
    observe_decision(o);
    obs_raw.swap(cr.obs);
  }
}

// Columns (decision idx[i], fine-tuned step k) for i < M, k < K, in (i, k) order: the input
// latent x_k, the output latent x_{k+1}, the observation, and the DDPM time t = K-1-k.
void Finetuner::Impl::build_step_batch(const RolloutBuffer& buf, const int* idx, int M, MatF& X,
                                       MatF& XN, MatF& OBS, std::vector<int>& t) const {
  const int cols = M * K;
  X.resize(A, cols);
  XN.resize(A, cols);
  OBS.resize(O, cols);
  t.resize(cols);
  for (int i = 0; i < M; ++i) {
    const int b = idx[i];
    for (int k = 0; k < K; ++k) {
      const int c = i * K + k;
      std::copy(buf.chain(b, k), buf.chain(b, k) + A, X.col(c).data());
      std::copy(buf.chain(b, k + 1), buf.chain(b, k + 1) + A, XN.col(c).data());
      gather_obs(buf, b, OBS.col(c).data());
      t[c] = K - 1 - k;
    }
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

// In groups of one minibatch (decisions_per_minibatch), each split into the update's fixed
// chunks: the chunks then have the width they have in the update, so the actor's
// workspaces keep their size (no reallocation) and each column's log-prob is computed by
// the same products as in the update. The last group is padded to the full width by
// repeating its last decision; the padding's log-probs are dropped.
void Finetuner::Impl::old_logprobs(const RolloutBuffer& buf, std::vector<float>& out) {
  const int B = buf.B();
  const int M = std::min(cfg.decisions_per_minibatch(), B);
  out.resize(static_cast<size_t>(B) * K);
  ws.idx_pad.resize(M);
  for (int s = 0; s < B; s += M) {
    const int n = std::min(M, B - s);
    for (int i = 0; i < M; ++i) ws.idx_pad[i] = s + std::min(i, n - 1);
    auto fill = [&](int c, StepBatch& sb) {
      const nn::Range r = nn::chunk_range(M, c, chunked_actor->n_chunks());
      build_step_batch(buf, ws.idx_pad.data() + r.begin, r.size, sb.X, sb.XN, sb.OBS, sb.t);
    };
    chunked_actor->logprobs(*pool, lp_spec(), fill, false);
    const auto& lp = chunked_actor->new_logprobs();
    std::copy(lp.begin(), lp.begin() + static_cast<size_t>(n) * K, out.begin() + static_cast<size_t>(s) * K);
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

// Times a stage into its metrics field and reports its begin and end to FinetuneOptions::on_stage.
struct Finetuner::Impl::StageScope {
  StageScope(const Impl& impl, Stage st, double& seconds) : impl_(impl), st_(st), seconds_(seconds) {
    impl_.stage(st_, true);
  }
  ~StageScope() {
    seconds_ = seconds_since(t0_);
    impl_.stage(st_, false);
  }
  const Impl& impl_;
  Stage st_;
  double& seconds_;
  Clock::time_point t0_ = Clock::now();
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
    if (critics->has_dia) {  // 4. DIA's critics
      update_q(m);
      update_vk(m);
    }
  }
  // Learning-rate schedules step once per iteration (DPPO: the actor's only after warm-up).
  if (itr >= cfg.n_critic_warmup_itr) actor_sched.step();
  critic_sched.step();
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
  if (itr % cfg.save_model_freq == 0 || itr == cfg.n_train_itr) save_checkpoint();
}

void Finetuner::Impl::evaluate_entering(IterationMetrics& m) {
  if (venv && cfg.val_freq > 0 && itr % cfg.val_freq == 0) {
    const auto r = evaluate_now();
    m.eval_return = r.mean_return;
    m.eval_success = r.success_rate;
  }
}

// SPEC 5 (outer GAE) and, for DIA, SPEC 6.3-6.4 (Qhat, V_k along the chains, inner GAE,
// scale matching, alpha mix). Writes cur.adv [B x K] and what the critic updates need.
void Finetuner::Impl::compute_advantages(IterationMetrics& m) {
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
  const OuterGaeResult& outer = cur.outer;
  m.adv_out_std = sample_sd(outer.advantages);
  if (!critics->has_dia) {
    repeat_over_chain_into(outer.advantages, K, cur.adv);  // DPPO: A_out repeated over k
  } else {
    inner_advantages(m);
  }
  for (float a : cur.adv)
    if (!finite(a)) throw NonFiniteError("non-finite advantage at iteration " + std::to_string(itr));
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

// SPEC 5: update_epochs over shuffled minibatches of decisions; the actor's clipped policy
// loss from n_critic_warmup_itr on, V regressed on the GAE returns in the same minibatches.
void Finetuner::Impl::ppo_update(IterationMetrics& m) {
  const RolloutBuffer& buf = cur.buf;
  const int B = buf.B();
  const bool actor_on = itr >= cfg.n_critic_warmup_itr;
  actor_opt.set_lr(actor_sched.lr());
  critics->value_opt.set_lr(critic_sched.lr());
  m.actor_lr = actor_sched.lr();
  m.critic_lr = critic_sched.lr();
  const int M = std::min(cfg.decisions_per_minibatch(), B);
  const int num_batch = std::max(1, B / M);  // DPPO: skip the last partial minibatch
  std::vector<int>& inds = ws.inds;
  inds.resize(B);
  std::iota(inds.begin(), inds.end(), 0);
  ws.v_obs.resize(O, M);
  ws.dv.resize(1, M);
  ws.a_mb.resize(static_cast<size_t>(M) * K);
  ws.old_mb.resize(static_cast<size_t>(M) * K);
  const LogprobSpec spec = lp_spec();
  double sum_pg = 0, sum_v = 0, sum_clip = 0, sum_ratio = 0, last_kl = 0;
  int steps = 0;
  bool stop = false;
  for (int epoch = 0; epoch < cfg.update_epochs && !stop; ++epoch) {
    shuffle_indices(inds, ppo_rng);
    for (int mb = 0; mb < num_batch && !stop; ++mb) {
      const int* idx = inds.data() + static_cast<size_t>(mb) * M;
      for (int i = 0; i < M; ++i)
        for (int k = 0; k < K; ++k) {
          ws.a_mb[static_cast<size_t>(i) * K + k] = cur.adv[static_cast<size_t>(idx[i]) * K + k];
          ws.old_mb[static_cast<size_t>(i) * K + k] = ws.old_lp[static_cast<size_t>(idx[i]) * K + k];
        }
      normalize_advantages(ws.a_mb);                        // SPEC 5.1
      apply_denoising_discount(ws.a_mb, denoise_discount);  // SPEC 5.2
      // SPEC 5.3-5.5 over the minibatch's fixed chunks (trainer/finetune/ppo_update.h); the
      // actor's gradient only once it is trained (after warm-up).
      auto fill = [&](int c, StepBatch& sb) {
        const nn::Range r = nn::chunk_range(M, c, chunked_actor->n_chunks());
        build_step_batch(buf, idx + r.begin, r.size, sb.X, sb.XN, sb.OBS, sb.t);
      };
      chunked_actor->logprobs(*pool, spec, fill, actor_on);
      const auto st = clipped_policy_loss(ws.a_mb, chunked_actor->new_logprobs(), ws.old_mb, clip_coef, K,
                                          actor_on ? &ws.g : nullptr);
      if (actor_on) chunked_actor->backward(*pool, spec, ws.g);
      // V(s) on the minibatch's decisions: 0.5 mean((V - return)^2), weighted by vf_coef.
      for (int i = 0; i < M; ++i) gather_obs(buf, idx[i], ws.v_obs.col(i).data());
      const MatF& v = critics->value.forward(ws.v_obs);
      double vl = 0;
      for (int i = 0; i < M; ++i) {
        const double diff = v(0, i) - cur.outer.returns[idx[i]];
        vl += diff * diff;
        ws.dv(0, i) = static_cast<float>(cfg.vf_coef * diff / M);
      }
      vl = 0.5 * vl / M;
      if (!finite(st.loss) || !finite(vl))
        throw NonFiniteError("non-finite loss at iteration " + std::to_string(itr) + " (policy loss " +
                             format_real(st.loss) + ", value loss " + format_real(vl) + ")");
      if (actor_on) {
        if (cfg.max_grad_norm) optim::clip_grad_norm(actor_opt.params(), *cfg.max_grad_norm);
        actor_opt.step();
      }
      critics->value.zero_grad();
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

// SPEC 6.2: V_k on its targets at every chain position (trainer/finetune/vk_update.h), in
// the PPO update's minibatch size.
void Finetuner::Impl::update_vk(IterationMetrics& m) {
  VkData d;
  d.n_decisions = cur.buf.B();
  d.positions = vk_positions;
  d.obs = &cur.vk_obs;
  d.x = &cur.vk_x;
  d.targets = &cur.vk_targets;
  const int M = std::min(cfg.decisions_per_minibatch(), d.n_decisions);
  m.vk_loss = update_inner_value(*critics, d, cfg.vk_update_epochs, M, ws.inds, vk_rng, itr, ws.vk);
}

// ---------------------------------------------------------------- state and checkpoints

std::vector<uint8_t> Finetuner::Impl::state_bytes() const {
  TrainerState st;
  st.itr = itr;
  st.env_steps = env_steps;
  st.session_counter = session_counter;
  st.ppo_rng = ppo_rng.state();
  st.q_rng = q_rng.state();
  st.vk_rng = vk_rng.state();
  st.gauss_rng = gauss_rng.state();
  st.scaler = scaler.state();
  st.actor_opt = actor_opt.state();
  st.value_opt = critics->value_opt.state();
  for (const auto& o : critics->q_opt) st.q_opt.push_back(o.state());
  st.has_vk_opt = critics->has_dia;
  if (critics->has_dia) st.vk_opt = critics->vk_opt.state();
  st.actor_sched = actor_sched.state();
  st.critic_sched = critic_sched.state();
  st.envs_started = envs_started;
  st.carry_obs_raw = carry_obs_raw;
  st.carry_done = carry_done;
  st.rows = rows;
  st.q_replay.assign(q_replay.begin(), q_replay.end());
  // Without reset_at_iteration the next iteration continues these episodes. None for a
  // trainer on the caller's environments (EnvSource::kExternal).
  if (venv) {
    const std::vector<uint8_t> env = venv->save_state();
    st.env_state.assign(env.begin(), env.end());
  }
  return encode_trainer_state(st);
}

void Finetuner::Impl::save_checkpoint() {
  fs::create_directories(ckpt_dir());
  const std::string tag = std::to_string(itr);
  const std::string dia = (ckpt_dir() / ("policy_" + tag + ".dia")).string();
  checkpoint::write_file_atomic(dia, snapshot());
  write_state_file((ckpt_dir() / ("state_" + tag + ".bin")).string(), state_bytes());  // + checksum
  // The pointer is written last: a crash before it leaves the previous pair in charge.
  write_text_atomic((ckpt_dir() / "latest").string(), tag + "\n");
  last_ckpt = dia;
}

void Finetuner::Impl::write_metrics() const {
  std::string csv = IterationMetrics::csv_header() + "\n", jsonl;
  for (const auto& r : rows) {
    csv += r.csv_row() + "\n";
    jsonl += r.json() + "\n";
  }
  write_text_atomic((fs::path(cfg.logdir) / "metrics.csv").string(), csv);
  write_text_atomic((fs::path(cfg.logdir) / "metrics.jsonl").string(), jsonl);
}

// ---------------------------------------------------------------- Finetuner

Finetuner::Finetuner(FinetuneConfig cfg, PolicyModel base, std::string config_text, EnvSource env)
    : impl_(std::make_unique<Impl>()) {
  impl_->env_source = env;
  impl_->init(std::move(cfg), std::move(base), std::move(config_text), nullptr);
}
Finetuner::Finetuner(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Finetuner::~Finetuner() = default;

const FinetuneConfig& Finetuner::config() const { return impl_->cfg; }
const std::vector<IterationMetrics>& Finetuner::metrics() const { return impl_->rows; }
int Finetuner::next_iteration() const { return impl_->itr; }
PolicyModel Finetuner::current_model() const { return impl_->snapshot(); }
std::string Finetuner::last_checkpoint() const { return impl_->last_ckpt; }
std::optional<EvalResult> Finetuner::final_eval() const { return impl_->final_eval; }

bool Finetuner::failed() const { return impl_->failed; }
const Dimensions& Finetuner::dims() const { return impl_->model.dims; }
uint64_t Finetuner::env_reset_seed() const { return env_seed(impl_->cfg.seed, impl_->itr); }
Finetuner::Phase Finetuner::phase() const { return impl_->phase; }
int Finetuner::decision() const { return impl_->phase == Phase::kUpdate ? impl_->cfg.n_steps : impl_->ro.t; }

namespace {
const char* phase_call(Finetuner::Phase p) {
  switch (p) {
    case Finetuner::Phase::kAct: return "act";
    case Finetuner::Phase::kObserve: return "observe";
    case Finetuner::Phase::kUpdate: return "update";
    case Finetuner::Phase::kDone: return "nothing (the run is complete: train.n_train_itr iterations)";
  }
  return "?";
}
// The first non-finite value of a[n] as "row r, value j", or "" if all are finite.
std::string first_non_finite(const float* a, size_t n, int row) {
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(a[i])) return "env " + std::to_string(i / row) + ", value " + std::to_string(i % row) + " is " + format_real(a[i]);
  return "";
}
}  // namespace

void Finetuner::Impl::require(Phase want, const char* call) const {
  if (failed) throw TrainerFailedError(std::string(call) + ": the trainer failed earlier (" + failed_message + ")");
  if (phase != want)
    throw CallOrderError(std::string(call) + " was called, but the trainer expects " + phase_call(phase) +
                         " (iteration " + std::to_string(itr) + ", decision " + std::to_string(ro.t) + " of " +
                         std::to_string(cfg.n_steps) + ")");
}

void Finetuner::Impl::fail(const char* call, const std::exception* e) {
  failed = true;
  failed_message = std::string(call) + " failed half-way" + (e ? std::string(": ") + e->what() : std::string());
}

void Finetuner::act(const float* obs_raw, float* actions_raw) {
  Impl& s = *impl_;
  s.require(Phase::kAct, "act");
  const std::string bad = first_non_finite(obs_raw, static_cast<size_t>(s.cfg.n_envs) * s.O, s.O);
  if (!bad.empty()) throw std::invalid_argument("act: observation of " + bad);
  try {
    s.act_decision(obs_raw, actions_raw);
  } catch (const std::exception& e) {
    s.fail("act", &e);
    throw;
  }
}

void Finetuner::observe(const ChunkOutcome& o) {
  Impl& s = *impl_;
  s.require(Phase::kObserve, "observe");
  const int N = s.cfg.n_envs;
  if (!o.reward || !o.terminated || !o.truncated || !o.next_obs)
    throw std::invalid_argument("observe: rewards, terminated, truncated and next_obs are required");
  for (int e = 0; e < N; ++e) {
    if (!std::isfinite(o.reward[e]))
      throw std::invalid_argument("observe: the reward of env " + std::to_string(e) + " is " + format_real(o.reward[e]));
    if (o.steps_executed && (o.steps_executed[e] < 1 || o.steps_executed[e] > s.act_steps))
      throw std::invalid_argument("observe: steps_executed of env " + std::to_string(e) + " is " +
                                  std::to_string(o.steps_executed[e]) + ", must be in [1, act_steps = " +
                                  std::to_string(s.act_steps) + "]");
    if (o.success_step && o.success_step[e] < -1)
      throw std::invalid_argument("observe: success_step of env " + std::to_string(e) + " is " +
                                  std::to_string(o.success_step[e]) + " (-1 = no success, else >= 0)");
  }
  std::string bad = first_non_finite(o.next_obs, static_cast<size_t>(N) * s.O, s.O);
  if (!bad.empty()) throw std::invalid_argument("observe: next_obs of " + bad);
  if (o.final_obs) {
    bad = first_non_finite(o.final_obs, static_cast<size_t>(N) * s.O, s.O);
    if (!bad.empty()) throw std::invalid_argument("observe: final_obs of " + bad);
  } else if (s.cfg.bootstrap_truncated) {
    for (int e = 0; e < N; ++e)
      if (o.truncated[e])
        throw std::invalid_argument("observe: env " + std::to_string(e) +
                                    " was truncated and train.bootstrap_truncated is on: final_obs is required");
  }
  try {
    s.observe_decision(o);
  } catch (const std::exception& e) {
    s.fail("observe", &e);
    throw;
  }
}

IterationMetrics Finetuner::update() {
  Impl& s = *impl_;
  s.require(Phase::kUpdate, "update");
  IterationMetrics m;
  try {
    m = s.update_iteration();
  } catch (const std::exception& e) {
    s.fail("update", &e);
    throw;
  }
  s.commit_iteration(m);
  s.write_outputs();  // an I/O error leaves the iteration in; the next write catches up
  return m;
}

void Finetuner::save_policy(const std::string& path) const {
  if (impl_->failed) throw TrainerFailedError("save: the trainer failed earlier (" + impl_->failed_message + ")");
  checkpoint::write_file_atomic(path, impl_->snapshot());
}

std::unique_ptr<Finetuner> Finetuner::resume(const std::string& run_dir, EnvSource env) {
  const fs::path dir(run_dir);
  std::ifstream lf(dir / "checkpoint" / "latest");
  std::string tag;
  if (!(lf >> tag)) throw std::runtime_error(run_dir + ": no checkpoint/latest (nothing to resume)");
  const auto bytes = read_file_bytes((dir / "config.yaml").string());
  const std::string text(bytes.begin(), bytes.end());
  auto c = config::Config::from_string(text, {}, (dir / "config.yaml").string());
  FinetuneConfig cfg = load_finetune_config(c);
  cfg.logdir = run_dir;
  PolicyModel saved;
  std::string err;
  const std::string dia = (dir / "checkpoint" / ("policy_" + tag + ".dia")).string();
  if (!checkpoint::read_file(dia, &saved, &err)) throw std::runtime_error(err);
  if (!saved.critics) throw std::runtime_error(dia + ": has no critics, cannot resume");
  auto impl = std::make_unique<Impl>();
  impl->env_source = env;
  const CriticWeights cw = *saved.critics;
  impl->init(cfg, saved, text, &cw);
  impl->load_state(read_state_file((dir / "checkpoint" / ("state_" + tag + ".bin")).string()));
  impl->phase = impl->itr >= cfg.n_train_itr ? Phase::kDone : Phase::kAct;
  if (std::to_string(impl->itr) != tag) throw std::runtime_error(run_dir + ": state and checkpoint disagree");
  impl->last_ckpt = dia;
  return std::unique_ptr<Finetuner>(new Finetuner(std::move(impl)));
}

void Finetuner::Impl::load_state(const std::vector<uint8_t>& bytes) {
  TrainerState st = decode_trainer_state(bytes);
  // What the format cannot check: that the state belongs to a run of this config.
  if (st.q_opt.size() != critics->q_opt.size()) throw std::runtime_error("trainer state: Q head count differs");
  if (st.envs_started && (st.carry_done.size() != static_cast<size_t>(cfg.n_envs) ||
                          st.carry_obs_raw.size() != static_cast<size_t>(cfg.n_envs) * O))
    throw std::runtime_error("trainer state: carried env observations do not match env.n_envs");
  if (st.q_replay.size() > static_cast<size_t>(cfg.q_replay_iterations))
    throw std::runtime_error("trainer state: more replayed Q iterations than dia.q_replay_iterations");
  for (const auto& q : st.q_replay) {
    const size_t B = static_cast<size_t>(q.n_steps) * q.n_envs;
    if (q.n_envs != cfg.n_envs || q.obs.size() != B * O || q.actions.size() != B * A ||
        q.last_obs.size() != static_cast<size_t>(q.n_envs) * O ||
        (cfg.bootstrap_truncated && q.final_obs.size() != B * O))
      throw std::runtime_error("trainer state: a replayed Q iteration has inconsistent sizes");
  }
  itr = static_cast<int>(st.itr);
  env_steps = st.env_steps;
  session_counter = st.session_counter;
  ppo_rng.set_state(st.ppo_rng);
  q_rng.set_state(st.q_rng);
  vk_rng.set_state(st.vk_rng);
  gauss_rng.set_state(st.gauss_rng);
  scaler.set_state(st.scaler);
  actor_opt.set_state(st.actor_opt);
  critics->value_opt.set_state(st.value_opt);
  for (size_t i = 0; i < st.q_opt.size(); ++i) critics->q_opt[i].set_state(st.q_opt[i]);
  if (st.has_vk_opt) critics->vk_opt.set_state(st.vk_opt);
  actor_sched.set_state(st.actor_sched);
  critic_sched.set_state(st.critic_sched);
  envs_started = st.envs_started;
  carry_obs_raw = std::move(st.carry_obs_raw);
  carry_done = std::move(st.carry_done);
  rows = std::move(st.rows);
  q_replay.assign(std::make_move_iterator(st.q_replay.begin()), std::make_move_iterator(st.q_replay.end()));
  // The environments, restored into this run's fresh VecEnv (same task, env count and
  // episode length, from config.yaml). With reset_at_iteration the next rollout resets
  // them anyway; without it, its episodes continue exactly where the saved run was.
  if (envs_started && venv) {
    if (st.env_state.empty())
      throw std::runtime_error("trainer state: the run was trained on the caller's environments through the "
                               "training C ABI (include/dia_train.h), not on a built-in task; resume it with "
                               "dia_trainer_resume");
    try {
      venv->restore_state(reinterpret_cast<const uint8_t*>(st.env_state.data()), st.env_state.size());
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(std::string("trainer state: ") + e.what());
    }
  }
}

void Finetuner::run(const FinetuneOptions& opt) {
  Impl& s = *impl_;
  if (!s.venv) throw std::logic_error("Finetuner::run needs the built-in environments (EnvSource::kBuiltin)");
  if (s.failed) throw TrainerFailedError("the trainer failed earlier: " + s.failed_message);
  if (s.phase != Phase::kAct && s.phase != Phase::kDone)
    throw CallOrderError("Finetuner::run: an iteration is half-way through act()/observe()");
  fs::create_directories(s.cfg.logdir);
  write_text_atomic((fs::path(s.cfg.logdir) / "config.yaml").string(), s.config_text);
  const bool tty = isatty(fileno(stderr));
  s.on_stage = opt.on_stage;
  const auto t_run = Clock::now();
  int done_here = 0;
  while (s.itr < s.cfg.n_train_itr) {
    if (opt.stop_after >= 0 && done_here >= opt.stop_after) return;
    IterationMetrics m;
    try {
      m = s.iterate();
    } catch (...) {
      s.failed = true;
      s.failed_message = "an iteration failed half-way";
      throw;
    }
    s.commit_iteration(m);
    ++done_here;
    s.write_outputs();
    if (opt.on_iteration) opt.on_iteration(m);
    if (opt.progress) {
      const double per = seconds_since(t_run) / done_here;
      const double eta = per * (s.cfg.n_train_itr - s.itr);
      char line[256];
      std::snprintf(line, sizeof line,
                    "[%3d/%d] env steps %lld | return %.2f | success %.2f | kl %.2g | %.1f s/itr | ETA %dm%02ds",
                    s.itr, s.cfg.n_train_itr, m.env_steps, m.train_return, m.train_success, m.approx_kl, per,
                    static_cast<int>(eta) / 60, static_cast<int>(eta) % 60);
      std::fprintf(stderr, tty ? "\r%s\033[K" : "%s\n", line);
      std::fflush(stderr);
    }
  }
  if (opt.progress && tty) std::fprintf(stderr, "\n");
  if (s.cfg.val_freq > 0) {
    // The final policy's deterministic evaluation (the iteration rows evaluate the policy
    // entering each iteration).
    const auto r = s.evaluate_now();
    std::ostringstream js;
    js << "{\"itr\": " << s.itr << ", \"episodes\": " << r.episodes << ", \"mean_return\": " << json_real(r.mean_return)
       << ", \"sd_return\": " << json_real(r.sd_return) << ", \"success_rate\": " << json_real(r.success_rate)
       << ", \"mean_time_to_first_success\": " << json_real(r.mean_time_to_first_success) << "}\n";
    write_text_atomic((fs::path(s.cfg.logdir) / "final_eval.json").string(), js.str());
    s.final_eval = r;
    if (opt.progress)
      std::fprintf(stderr, "dia finetune: final deterministic eval: return %.3f, success %.3f (%d episodes)\n",
                   r.mean_return, r.success_rate, r.episodes);
  }
  if (opt.plot) {
    std::string err;
    const auto csv = (fs::path(s.cfg.logdir) / "metrics.csv").string();
    if (!plot_learning_curve(csv, (fs::path(s.cfg.logdir) / "learning_curve.png").string(), s.cfg.name, &err))
      std::fprintf(stderr, "dia: warning: %s\n", err.c_str());
    if (s.critics->has_dia &&
        !plot_critic_health(csv, (fs::path(s.cfg.logdir) / "critics.png").string(), s.cfg.name, &err))
      std::fprintf(stderr, "dia: warning: %s\n", err.c_str());
  }
}

namespace {
// Writes a gnuplot script beside the PNG (png + ".gp", kept for re-plotting) and runs it.
bool run_gnuplot(const std::string& png, const std::string& script, std::string* error) {
  const std::string gp = png + ".gp";
  std::ofstream(gp) << script;
  const std::string cmd = "gnuplot '" + gp + "' 2>/dev/null";
  if (std::system(cmd.c_str()) != 0) {
    if (error) *error = "gnuplot failed on " + gp;
    return false;
  }
  return true;
}
}  // namespace

bool plot_learning_curve(const std::string& metrics_csv, const std::string& png,
                         const std::string& title, std::string* error) {
  std::ostringstream g;
  g << "set terminal pngcairo size 900,500\nset output '" << png << "'\n"
    << "set datafile separator ','\nset datafile missing 'NaN'\nset key autotitle columnhead bottom right\n"
    << "set title '" << title << "' noenhanced\nset xlabel 'iteration'\nset ylabel 'episode return'\n"
    << "set grid\nplot '" << metrics_csv << "' using 1:3 with linespoints title 'train (exploring)', "
    << "'' using 1:7 with points pt 7 title 'eval (deterministic)'\n";
  return run_gnuplot(png, g.str(), error);
}

bool plot_critic_health(const std::string& metrics_csv, const std::string& png, const std::string& title,
                        std::string* error) {
  // Columns by name (gnuplot 5 reads the CSV header), so a new metric column moves nothing.
  std::ostringstream g;
  g << "set terminal pngcairo size 900,700\nset output '" << png << "'\n"
    << "set datafile separator ','\nset datafile missing 'NaN'\nset key noenhanced bottom right\n"
    << "set multiplot layout 2,1 title '" << title << ": critic health (SPEC 6.1)' noenhanced\n"
    << "set grid\nset ylabel 'correlation / ratio'\nset yrange [-1:*]\n"
    << "plot '" << metrics_csv << "' using 1:'q_return_corr' with linespoints title 'corr(Qhat, R_t)', "
    << "'' using 1:'q_sd_ratio' with linespoints title 'sd(Qhat)/sd(R_t)', "
    << "'' using 1:'adv_in_out_corr' with linespoints title 'corr(sum A_in, A_out)'\n"
    << "set yrange [*:*]\nset xlabel 'iteration'\nset ylabel 'c_B'\n"
    << "plot '" << metrics_csv << "' using 1:'c_b' with linespoints title 'c_B = sd(A_out)/sd(A_in)'\n"
    << "unset multiplot\n";
  return run_gnuplot(png, g.str(), error);
}

}  // namespace dia::finetune
