// One iteration's metrics and the one table that names them (issue 15, item 2).
//
// Adding a metric is two lines: its field in IterationMetrics (below) and its row in
// kColumns (metrics.cpp). The table's order is the column order of metrics.csv and the key order of
// metrics.jsonl; the trainer state stores the rows as numbers under these names, and tests
// read a metric by name (metric(m, name)), never by position.
#pragma once

#include <string>
#include <vector>

namespace dia::finetune {

// One row of metrics.csv / metrics.jsonl. NaN where a value does not apply (e.g. the
// inner-advantage figures of a DPPO run, eval figures of an iteration without eval).
struct IterationMetrics {
  int itr = 0;
  long long env_steps = 0;          // cumulative env steps after this iteration's rollout
  double train_return = 0;          // mean raw return of the episodes finished this iteration
  double train_success = 0;         // their success rate (best chunk reward / act_steps >= threshold,
                                    // or the task's own criterion: Env::success_criterion)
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

  // Defined by the table (metrics.cpp).
  static std::string csv_header();
  std::string csv_row() const;
  std::string json() const;
  // The same values with the wall times left out, for equality checks across runs.
  std::string json_without_times() const;
};

// The metric called name of m, as a double (integer columns exactly). Throws
// std::out_of_range naming an unknown metric.
double metric(const IterationMetrics& m, const std::string& name);
void set_metric(IterationMetrics& m, const std::string& name, double value);

// One column of the table. Exactly one of the three member pointers is set: integer
// columns print as integers, real ones with 9 significant digits (CSV: NaN / Infinity /
// -Infinity; JSON: null for a non-finite value).
struct MetricColumn {
  const char* name;
  int IterationMetrics::*i32 = nullptr;
  long long IterationMetrics::*i64 = nullptr;
  double IterationMetrics::*real = nullptr;
  bool wall_time = false;  // t_*: differs between identical runs

  double get(const IterationMetrics& m) const;
  // Throws std::invalid_argument when an integer column gets a non-integer (NaN, 1.5, 1e300).
  void set(IterationMetrics& m, double v) const;
  std::string csv(const IterationMetrics& m) const;
  std::string json(const IterationMetrics& m) const;
};

// Every column, in file order.
const std::vector<MetricColumn>& metric_columns();
// The column called name, or nullptr.
const MetricColumn* find_metric(const std::string& name);
// Names of the non-time columns.
std::vector<std::string> metric_names_without_times();

// A real as the files print it: 9 significant digits, NaN / Infinity / -Infinity.
std::string format_real(double v);
// The same for JSON, where a non-finite value is null.
std::string json_real(double v);

// A metrics.csv row back into metrics, its cells named by header (the column names of the
// file that wrote it, in order). Throws std::runtime_error naming a bad cell or a count
// that differs from the header's. Used to read trainer states of format DIA_FT3, which
// stored rows as CSV text.
IterationMetrics metrics_from_csv_row(const std::string& row, const std::vector<std::string>& header);

}  // namespace dia::finetune
