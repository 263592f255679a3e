// The fine-tuning trainer's private state (Finetuner::Impl) and the helpers its parts
// share. Included only by the trainer's own files, one per concern (issue 15):
//   finetune.cpp          set-up and one iteration as a table of contents: the stages
//                         after the rollout (advantages, PPO epochs, DIA's critics);
//   finetune_rollout.cpp  the rollout, one decision at a time (act / observe);
//   finetune_state.cpp    checkpoints, metrics files, the trainer state and resume;
//   finetune_api.cpp      the public Finetuner: call-order checks, input checks, run();
//   plots.cpp             the learning-curve and critic-health PNGs.
#pragma once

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
#include "trainer/finetune/episode_success.h"
#include "trainer/finetune/evaluate.h"
#include "trainer/finetune/logprob.h"
#include "trainer/finetune/metrics.h"
#include "trainer/finetune/ppo_math.h"
#include "trainer/finetune/ppo_update.h"
#include "trainer/finetune/q_update.h"
#include "trainer/finetune/q_update_td.h"
#include "trainer/finetune/reward_scaler.h"
#include "trainer/finetune/run_state.h"
#include "trainer/finetune/trainer_state.h"
#include "trainer/finetune/vk_update.h"
#include "trainer/nn/ddpm_mean.h"
#include "trainer/optim/scheduler.h"

namespace dia::finetune {

namespace fs = std::filesystem;

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using Clock = std::chrono::steady_clock;
inline double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// The trainer's RNG streams (PhiloxStream stream ids). Each purpose has its own stream so
// DIA's critics never shift the draws DPPO makes: with alpha = 0, DIA's actor update is
// DPPO's bit for bit (test FinetuneLoop.AlphaZeroIsDppo).
enum Stream : uint32_t { kPpoShuffle = 1, kQShuffle = 2, kVkShuffle = 3, kGaussDeltas = 4, kNoiseControl = 8 };
// Session seed and env reset seeds derive from cfg.seed (docs/FINETUNE.md).
inline uint64_t session_seed(uint64_t seed) { return models::derive_seed(seed, 0x5e55, 0); }
inline uint64_t env_seed(uint64_t seed, int itr) { return models::derive_seed(seed, 0xe0e0, static_cast<uint64_t>(itr)); }
inline uint64_t eval_seed(uint64_t seed) { return models::derive_seed(seed, 0xe7a1, 0); }
// The authors' recipe samples a' ~ pi(.|s_{t+1}) for Q's TD targets from a session of its own.
inline uint64_t next_action_seed(uint64_t seed) { return models::derive_seed(seed, 0xa9e1, 0); }

inline bool finite(double x) { return std::isfinite(x); }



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
  // The authors' recipe: Q's and V_k's own schedules (critic_lr_scheduler's shape, their own max lr).
  optim::CosineAnnealingWarmupRestarts q_sched{optim::CosineWarmupConfig{}};
  optim::CosineAnnealingWarmupRestarts vk_sched{optim::CosineWarmupConfig{}};
  RunningRewardScaler scaler;
  PhiloxStream ppo_rng, q_rng, vk_rng, gauss_rng, noise_rng;
  uint64_t session_counter = 0;
  uint64_t next_action_counter = 0;  // the a' session's counter (authors' recipe)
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
    std::vector<int> pair_mb, dec_mb, step_mb;  // the minibatch's pairs b*K+k, their b and k
    std::vector<int> vk_inds;                   // the authors' V_k update's decision order
    MatF v_obs, dv;
    QUpdateWorkspace q;
    TdWorkspace td;
    VkUpdateWorkspace vk;
  } ws;
  // V_k's chain positions: K, or K + 1 (the authors' recipe; v2's gae_return without flat_gae)
  int vk_positions = 0;
  int pair_cols = 0;      // (decision, step) columns per PPO minibatch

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
    std::vector<float> noise;         // [B x K] the noise control's draws
    TdTrace td_trace;                 // Q's targets, kept for the dump
    std::vector<MlpWeights> q_targets_before;  // the dump: the target heads Q's targets read
  } cur;
  std::string dump_dir;  // FinetuneOptions::dump_dir: the authors' update's inputs and outputs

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
    // The authors' recipe: the a' sampler for Q's targets, of the same actor (Q is fitted
    // before the PPO update changes it), made here so the update stages allocate nothing.
    std::unique_ptr<Session> next_sess;
    int t = 0;                       // decisions observed
    std::vector<uint8_t> first_now, ep_started;
    std::vector<double> ep_ret, ep_best;
    std::vector<int> ep_first_success;
    double sum_ret = 0, sum_succ = 0, sum_tfs = 0;
    SuccessRule succeeded;  // episode_success.h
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
  void outer_advantages(IterationMetrics& m);
  void inner_advantages(IterationMetrics& m);
  void inner_advantages_authors(IterationMetrics& m);
  void update_q_authors(IterationMetrics& m);
  void update_vk_authors(IterationMetrics& m);
  void dump_iteration() const;
  // gradient_diagnostics.cpp: the actor gradient of -mean(adv * logprob) over the pairs whose
  // decision is in the half `half` (0, 1; -1 all), in double, flattened.
  std::vector<double> policy_gradient(const std::vector<float>& adv, int half);
  GradientDiagnostics gradient_cosines();
  void ppo_update(IterationMetrics& m);
  // The minibatch's pairs (ws.pair_mb, ws.dec_mb, ws.step_mb), advantages and old log-probs.
  void gather_minibatch(const int* idx, int n);
  double value_loss(const int* dec, int n);       // V(s)'s loss; its gradient in ws.dv
  void update_q(IterationMetrics& m);
  void update_vk(IterationMetrics& m);
  // Decision b's normalised observation (O floats) to dst: the one gather of every batch.
  void gather_obs(const RolloutBuffer& buf, int b, float* dst) const {
    std::copy_n(buf.obs.data() + static_cast<size_t>(b) * O, O, dst);
  }
  TdData replay_block(const QReplayItem& it, std::vector<float>& last_values, std::vector<float>& returns);
  void old_logprobs(const RolloutBuffer& buf, std::vector<float>& out);
  void build_step_batch(const RolloutBuffer& buf, const int* pairs, int n, MatF& X, MatF& XN,
                        MatF& OBS, std::vector<int>& t) const;
  // Chunk c's pair range of a minibatch of n_cols pairs: in whole decisions (K pairs each)
  // under the decisions and samples units, which keeps their chunks as they always were.
  nn::Range pair_chunk(int n_cols, int c) const;
  LogprobSpec lp_spec() const;
  void save_checkpoint();
  std::vector<uint8_t> state_bytes() const;
  void load_state(const std::vector<uint8_t>& bytes);
  PolicyModel snapshot() const;
  EvalResult evaluate_now() const;
  void write_metrics() const;
  fs::path ckpt_dir() const { return fs::path(cfg.logdir) / "checkpoint"; }
};

}  // namespace dia::finetune
