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

namespace dia::finetune {

// One row of metrics.csv / metrics.jsonl. NaN where a value does not apply (e.g. the
// inner-advantage figures of a DPPO run, eval figures of an iteration without eval).
struct IterationMetrics {
  int itr = 0;
  long long env_steps = 0;          // cumulative env steps after this iteration's rollout
  double train_return = 0;          // mean raw return of the episodes finished this iteration
  double train_success = 0;         // their success rate (best chunk reward / act_steps >= threshold)
  double train_time_to_success = 0; // mean env step of first success (successful episodes)
  int train_episodes = 0;
  double eval_return = 0, eval_success = 0;  // deterministic eval before this iteration's update
  double approx_kl = 0, clipfrac = 0, ratio = 0;
  double pg_loss = 0, v_loss = 0, explained_variance = 0;
  double adv_out_std = 0, adv_in_std = 0, c_b = 0;
  double adv_in_out_corr = 0;       // corr over decisions of sum_k A_in and A_out (diagnostic)
  double q_return_corr = 0;         // SPEC 6.1 health: corr(Qhat(s_t, a_t), R_t), pre-update Qhat
  double q_sd_ratio = 0;            // sd(Qhat) / sd(R_t)
  double q_loss = 0, vk_loss = 0;
  int minibatches = 0;              // PPO minibatch steps taken (target-KL stop shows here)
  double actor_lr = 0, critic_lr = 0;
  double t_rollout = 0, t_advantage = 0, t_update = 0, t_critics = 0, t_eval = 0, t_total = 0;

  static std::string csv_header();
  std::string csv_row() const;
  std::string json() const;
  // The same values with the wall times left out, for equality checks across runs.
  std::string json_without_times() const;
};

struct FinetuneOptions {
  bool progress = true;   // progress bar on stderr
  bool plot = true;       // learning-curve PNG at the end (gnuplot)
  // Stop (as if killed) after this many iterations of this call; < 0 = run to the end.
  int stop_after = -1;
  std::function<void(const IterationMetrics&)> on_iteration;
};

class Finetuner {
 public:
  // A fresh run from a pre-trained model. config_text is the effective YAML (stored in the
  // run directory so --resume can rebuild the configuration).
  Finetuner(FinetuneConfig cfg, PolicyModel base, std::string config_text);
  ~Finetuner();
  // Continues the run in run_dir from its last saved iteration.
  static std::unique_ptr<Finetuner> resume(const std::string& run_dir);

  void run(const FinetuneOptions& opt = {});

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
