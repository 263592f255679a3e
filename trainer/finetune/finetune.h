// DPPO and DIA fine-tuning of a pre-trained diffusion policy (SPEC 5, 6; issue 5).
//
// One iteration, in the order Finetuner::iterate() reads (the paper's algorithm):
//   1. rollout: n_envs x n_steps decisions with the runtime's exploring sampler, chains
//      recorded; chunk rewards; running reward scaling;
//   2. advantages with the critics as they are before this iteration's updates: outer GAE
//      with V; for DIA the Q ensemble's Qhat, V_k along the chains, the inner GAE, scale
//      matching and the alpha mix (DPPO = DIA with alpha = 0 and no DIA critics);
//   3. PPO update epochs over shuffled minibatches of decisions: log-probs of the
//      fine-tuned actor, denoising discount, per-step clip, target-KL early stop, critic
//      warm-up; V regressed on the GAE returns in the same minibatches (DPPO);
//   4. DIA critic updates: Q heads on TD targets, target copy, V_k on Qhat;
//   5. metrics (CSV + JSONL), checkpoint (.dia with critics + trainer state, atomic).
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "runtime/model.h"
#include "trainer/finetune/evaluate.h"
#include "trainer/finetune/finetune_config.h"
#include "trainer/finetune/metrics.h"

namespace dia::finetune {

// The stages of one iteration, in the order iterate() runs them.
enum class Stage { kEval, kRollout, kAdvantages, kUpdate, kCritics };

struct FinetuneOptions {
  bool progress = true;   // progress bar on stderr
  bool plot = true;       // learning-curve PNG at the end (gnuplot)
  // Stop (as if killed) after this many iterations of this call; < 0 = run to the end.
  int stop_after = -1;
  std::function<void(const IterationMetrics&)> on_iteration;
  // Called as each stage of an iteration begins (begin = true) and ends, on the calling
  // thread: tests count heap allocations per stage with it (tests/finetune, FinetuneAlloc).
  std::function<void(Stage, bool begin)> on_stage;
  // DIA, authors' recipe: when set, every iteration writes what its critic update and
  // inner advantages computed to dump_dir/itr_<i>/ (raw little-endian float32 arrays and
  // manifest.txt; docs/FINETUNE.md, "The update's dump"), which tests/oracle checks
  // against an independent implementation.
  std::string dump_dir;
};

// Who steps the environments (issue 16). kBuiltin: the trainer owns a models::VecEnv of
// cfg.env_name and run() drives it (`dia finetune`). kExternal: the caller owns its
// environments and drives each iteration with act() / observe() / update() (the training
// C ABI, include/dia_train.h); the trainer builds no env and never evaluates (the eval
// columns stay NaN), and a run directory is written only when cfg.logdir is non-empty.
enum class EnvSource { kBuiltin, kExternal };

// One decision's outcome for all N envs, what observe() takes: the results of executing
// the first act_steps actions of each env's chunk with DPPO's MultiStep semantics (stop
// at the episode's end; an ended episode is reset at once). Raw units; O = cond_steps *
// obs_dim.
struct ChunkOutcome {
  const double* reward = nullptr;       // [N] sum of the env rewards over the executed steps
  const uint8_t* terminated = nullptr;  // [N] nonzero: the task ended the episode in this chunk
  const uint8_t* truncated = nullptr;   // [N] nonzero: the time limit ended it
  const float* next_obs = nullptr;      // [N x O] the next decision's obs (the reset obs where it ended)
  const float* final_obs = nullptr;     // [N x O] the ended episode's last obs; nullptr = next_obs
  const int* steps_executed = nullptr;  // [N] env steps run (1..act_steps); nullptr = act_steps each
  const int* success_step = nullptr;    // [N] elapsed_steps of the chunk's first success, -1 none; nullptr = none
};

// A call made when another was due (act before observe, update mid-iteration, ...). Thrown
// before anything changes: the trainer stays usable.
struct CallOrderError : std::logic_error {
  using std::logic_error::logic_error;
};
// A call on a trainer that failed earlier (a non-finite loss, an overflowing network): its
// state is no longer consistent, only destruction remains.
struct TrainerFailedError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Cosines between actor gradients -d/dtheta mean(A * logprob) over the iteration's (decision,
// step) pairs, for A = A_out (repeated over the chain), alpha c A_in, and the noise control
// (independent Gaussian noise of alpha c A_in's sd). The decisions are split in two halves
// by environment (independent episodes): a self-cosine is between the two halves' gradients
// of one advantage, the reliability of its direction; the others use all decisions.
struct GradientDiagnostics {
  int itr = 0;
  double cos_in_out = 0, cos_noise_out = 0;           // the control is the zero line
  double self_cos_out = 0, self_cos_in = 0, self_cos_noise = 0;
  double norm_in_over_out = 0;                        // |g(alpha c A_in)| / |g(A_out)|
  double c = 0, sd_a_in = 0, sd_a_out = 0;            // scale factor, population sds
};

class Finetuner {
 public:
  // A fresh run from a pre-trained model. config_text is the effective YAML (stored in the
  // run directory so --resume can rebuild the configuration).
  Finetuner(FinetuneConfig cfg, PolicyModel base, std::string config_text,
            EnvSource env = EnvSource::kBuiltin);
  ~Finetuner();
  // Continues the run in run_dir from its last saved iteration. With kExternal the saved
  // built-in env state (if any) is ignored: the caller's environments take over.
  // at_iteration >= 0: from that iteration's checkpoint instead (checkpoint/state_<i>.bin
  // must exist: save_model_freq or train.save_model_itrs wrote it).
  static std::unique_ptr<Finetuner> resume(const std::string& run_dir, EnvSource env = EnvSource::kBuiltin,
                                           int at_iteration = -1);

  // The reviewer's D2 diagnostic (docs/FINETUNE.md, "Gradient directions"), DIA's authors'
  // recipe on the built-in envs: runs the next iteration's rollout, critic fits and
  // advantages, then, instead of the PPO update, the actor's policy gradient at ratio 1
  // from each advantage alone. Nothing is written; the trainer is consumed (failed after).
  GradientDiagnostics diagnose_gradients();

  // kBuiltin: runs the remaining iterations on the built-in envs, each through act() /
  // observe() / update() below, then the final evaluation and plots.
  void run(const FinetuneOptions& opt = {});

  // ---- The per-decision interface (both run() and include/dia_train.h use it) ----------
  // Phase of the current iteration: n_steps x (act, observe), then update; kDone once
  // train.n_train_itr iterations are in. A call out of its phase throws CallOrderError,
  // bad input std::invalid_argument, both before any change.
  enum class Phase { kAct, kObserve, kUpdate, kDone };
  Phase phase() const;
  int decision() const;  // decisions of the current iteration already observed (0..n_steps)
  // obs_raw [N x O] -> actions_raw [N x Ta x Da] with the exploring sampler; the chains,
  // normalised obs and episode starts are recorded. The first act of an iteration builds
  // the rollout policy from the current actor.
  void act(const float* obs_raw, float* actions_raw);
  // The outcome of executing the chunks act() returned. The n_steps-th observe ends the
  // rollout (phase kUpdate).
  void observe(const ChunkOutcome& outcome);
  // Advantages, PPO epochs, the DIA critics, schedules; appends the metrics row and, with
  // a run directory, writes metrics.csv/jsonl and the checkpoint when due (as run() does).
  // Throws NonFiniteError (then the trainer is failed) or the I/O error of a write (the
  // iteration is in; the files lag until the next write).
  IterationMetrics update();
  // The .dia (actor, critics, metadata) as it is now, atomically written.
  void save_policy(const std::string& path) const;
  // True once a call failed half-way (TrainerFailedError from then on).
  bool failed() const;
  // The checkpoint's shapes, with this run's act_steps.
  const Dimensions& dims() const;
  // The seed the built-in envs are reset with at the start of the current iteration.
  uint64_t env_reset_seed() const;

  const FinetuneConfig& config() const;
  const std::vector<IterationMetrics>& metrics() const;  // every iteration of the run so far
  int next_iteration() const;
  PolicyModel current_model() const;  // actors + critics as they are now
  std::string last_checkpoint() const;  // path of the last .dia written ("" if none)
  // The deterministic evaluation of the final policy, when the run finished with val_freq > 0.
  std::optional<EvalResult> final_eval() const;

  struct Impl;

 private:
  explicit Finetuner(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Thrown when a loss or an advantage becomes NaN/Inf; nothing is written after it.
struct NonFiniteError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The front end of `dia finetune`: loads the YAML with overrides, loads (or, with
// bootstrap.pretrain_config, trains) the base policy, runs. Returns the run directory.
std::string run_finetune_from_config(const std::string& config_path,
                                     const std::vector<std::string>& overrides,
                                     const FinetuneOptions& opt);

// Learning curve (train and eval return per iteration) from a run's metrics.csv to png.
bool plot_learning_curve(const std::string& metrics_csv, const std::string& png,
                         const std::string& title, std::string* error);
// The DIA critics' health over iterations (critics.png): q_return_corr, q_sd_ratio and
// adv_in_out_corr in one panel, c_B in the other. Same contract as plot_learning_curve.
bool plot_critic_health(const std::string& metrics_csv, const std::string& png, const std::string& title,
                        std::string* error);

}  // namespace dia::finetune
