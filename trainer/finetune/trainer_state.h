// The trainer state saved beside each fine-tuning checkpoint (checkpoint/state_N.bin, in the
// sealed container of run_state.h) so that `dia finetune --resume` continues exactly: what it
// holds, and its one encoder and decoder. Finetuner fills a TrainerState from its live run
// and applies a decoded one to a fresh run, checking it against the run's config there; the
// fuzz harness (bench/fuzz/fuzz_state.cpp) drives the same decoder.
//
// Formats: DIA_FT2 appended the VecEnv state (docs/FINETUNE.md, "Determinism and exact
// resume"), DIA_FT3 the Q replay; DIA_FT4 stores the metric rows as numbers under their
// column names, where DIA_FT3 stored CSV and JSON text; DIA_FT5 (written) appends the
// authors' recipe's state (a' sampler counter, Q and V_k schedules, noise stream). DIA_FT3
// and DIA_FT4 are still read (runs of recipe v2, which has none of that state); DIA_FT1
// and DIA_FT2 are refused with a message that says why.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "runtime/rng.h"
#include "trainer/finetune/finetune.h"
#include "trainer/finetune/reward_scaler.h"
#include "trainer/optim/adamw.h"
#include "trainer/optim/scheduler.h"

namespace dia::finetune {

// One iteration's Q-regression data kept for dia.q_replay_iterations > 1 (SPEC 6.1): the
// targets are recomputed from it with the networks as they are when it is replayed.
struct QReplayItem {
  int n_steps = 0, n_envs = 0;
  std::vector<float> obs, actions, rewards;  // [B x O], [B x A] normalised, [B] scaled
  std::vector<uint8_t> dones, terminated, truncated;
  std::vector<float> last_obs, final_obs;  // [N x O], [B x O] (bootstrap_truncated)
};

struct TrainerState {
  int64_t itr = 0;  // next iteration to run
  int64_t env_steps = 0;
  uint64_t session_counter = 0;
  PhiloxStream::State ppo_rng{}, q_rng{}, vk_rng{}, gauss_rng{};
  RunningRewardScaler::State scaler{};
  optim::AdamW::State actor_opt, value_opt;
  std::vector<optim::AdamW::State> q_opt;  // one per Q head
  bool has_vk_opt = false;                 // DIA: the V_k network's optimiser follows
  optim::AdamW::State vk_opt;
  optim::CosineAnnealingWarmupRestarts::State actor_sched{}, critic_sched{};
  bool envs_started = false;
  std::vector<float> carry_obs_raw;  // env observations carried across iterations
  std::vector<uint8_t> carry_done;
  std::vector<IterationMetrics> rows;  // metrics.csv so far
  std::vector<QReplayItem> q_replay;   // oldest first
  // Every env's simulation and task state (models::VecEnv::save_state); empty for a run
  // trained on the caller's environments through the training C ABI.
  std::string env_state;
  // DIA_FT5 only (has_authors_state): the authors' recipe.
  bool has_authors_state = false;
  uint64_t next_action_counter = 0;
  optim::CosineAnnealingWarmupRestarts::State q_sched{}, vk_sched{};
  PhiloxStream::State noise_rng{};
};

// The payload in format DIA_FT5 (seal it with seal_state before writing).
std::vector<uint8_t> encode_trainer_state(const TrainerState& s);
// A DIA_FT5, DIA_FT4 or DIA_FT3 payload. Throws std::runtime_error("trainer state: ...") naming
// what is wrong: an old or unknown format, a truncated field, a metric this build does not
// know, a replayed iteration whose arrays disagree with its own sizes, trailing bytes.
// Checks against a run's config (env count, dimensions, head count) are the caller's.
TrainerState decode_trainer_state(const std::vector<uint8_t>& payload);

}  // namespace dia::finetune
