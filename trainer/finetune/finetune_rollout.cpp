// The rollout of one iteration, one decision at a time (SPEC 5 "Rollout").
#include "trainer/finetune/finetuner_impl.h"

namespace dia::finetune {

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
  // The envs' chunks are sampled on train.n_threads threads (issue 13's batch split): the
  // same bits as one thread, and the sampling no longer leaves the second core idle while
  // the VecEnv waits for actions.
  so.threads = std::max(1, std::min(cfg.train_n_threads, N));
  ro.sess = std::make_unique<Session>(*ro.policy, so);
  ro.sess->set_counter(session_counter);
  if (cfg.uses_dia_critics() && cfg.authors()) {
    SessionOptions no;
    no.seed = next_action_seed(cfg.seed);  // its own noise stream, counter kept across iterations
    no.deterministic = false;
    no.max_batch = B;
    no.threads = std::max(1, std::min(cfg.train_n_threads, B));
    ro.next_sess = std::make_unique<Session>(*ro.policy, no);
    ro.next_sess->set_counter(next_action_counter);
  }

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
  ro.succeeded = SuccessRule::make(
      cfg.best_reward_threshold_for_success,
      venv && venv->success_criterion() == models::Env::SuccessCriterion::kStepSuccess,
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
        const bool ok = ro.succeeded(ro.ep_best[e], ro.ep_first_success[e]);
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
  if (!ro.next_sess) ro.policy.reset();  // else kept for the a' sampler (update_q_authors)
  IterationMetrics& m = pending;
  m.env_steps = env_steps;
  m.train_episodes = ro.n_ep;
  m.train_return = ro.n_ep ? ro.sum_ret / ro.n_ep : kNaN;
  m.train_success = ro.n_ep && ro.succeeded.defined() ? ro.sum_succ / ro.n_ep : kNaN;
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

}  // namespace dia::finetune
