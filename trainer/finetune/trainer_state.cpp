#include "trainer/finetune/trainer_state.h"

#include <limits>
#include <stdexcept>

#include "trainer/finetune/metrics.h"
#include "trainer/finetune/run_state.h"

namespace dia::finetune {

namespace {

constexpr uint64_t kMagicFt5 = 0x3554465f414944ull;  // "DIA_FT5"
constexpr uint64_t kMagicFt4 = 0x3454465f414944ull;  // "DIA_FT4"
constexpr uint64_t kMagicFt3 = 0x3354465f414944ull;  // "DIA_FT3"
constexpr uint64_t kMagicFt2 = 0x3254465f414944ull;  // "DIA_FT2"
constexpr uint64_t kMagicFt1 = 0x3154465f414944ull;  // "DIA_FT1"

std::vector<float> as_floats(const std::vector<uint8_t>& v) { return std::vector<float>(v.begin(), v.end()); }
// Flags (done, terminated, truncated) are stored as floats 0 and 1; anything else is corrupt
// (and casting, say, 1e25 to uint8_t would be undefined behaviour).
std::vector<uint8_t> as_flags(const std::vector<float>& v) {
  std::vector<uint8_t> out(v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    if (v[i] != 0.0f && v[i] != 1.0f) throw std::runtime_error("trainer state: a flag is neither 0 nor 1");
    out[i] = v[i] != 0.0f;
  }
  return out;
}

// DIA_FT4 metric rows: the column names, then each row's values in that order. A name this
// build does not know is refused (a newer dia wrote the file); a column the file lacks is NaN.
std::vector<IterationMetrics> read_rows(ByteReader& r) {
  const uint64_t n_cols = r.u64();
  if (n_cols > 4096) throw std::runtime_error("trainer state: " + std::to_string(n_cols) + " metric columns");
  std::vector<const MetricColumn*> cols;
  bool has_itr = false;
  for (uint64_t i = 0; i < n_cols; ++i) {
    const std::string name = r.str();
    const MetricColumn* c = find_metric(name);
    if (!c) throw std::runtime_error("trainer state: unknown metric '" + name + "' (written by a newer dia?)");
    has_itr = has_itr || name == "itr";
    cols.push_back(c);
  }
  if (!has_itr) throw std::runtime_error("trainer state: the metric rows have no itr column");
  IterationMetrics absent;  // integer columns a file lacks stay 0
  for (const auto& c : metric_columns())
    if (c.real) c.set(absent, std::numeric_limits<double>::quiet_NaN());
  const uint64_t n = r.u64();
  std::vector<IterationMetrics> rows;
  for (uint64_t i = 0; i < n; ++i) {
    const std::vector<double> v = r.f64s();
    if (v.size() != cols.size())
      throw std::runtime_error("trainer state: metrics row " + std::to_string(i) + " has " + std::to_string(v.size()) +
                               " values, its header " + std::to_string(cols.size()));
    IterationMetrics m = absent;
    try {
      for (size_t j = 0; j < v.size(); ++j) cols[j]->set(m, v[j]);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error("trainer state: metrics row " + std::to_string(i) + ": " + e.what());
    }
    rows.push_back(m);
  }
  return rows;
}

// DIA_FT3 metric rows: each row's CSV and JSON text, in the 31 columns of that format.
std::vector<IterationMetrics> read_rows_ft3(ByteReader& r) {
  static const std::vector<std::string> kFt3Columns = {
      "itr", "env_steps", "train_return", "train_success", "train_time_to_success", "train_episodes",
      "eval_return", "eval_success", "approx_kl", "clipfrac", "ratio", "pg_loss", "v_loss",
      "explained_variance", "adv_out_std", "adv_in_std", "c_b", "adv_in_out_corr", "q_return_corr",
      "q_sd_ratio", "q_loss", "vk_loss", "minibatches", "actor_lr", "critic_lr", "t_rollout",
      "t_advantage", "t_update", "t_critics", "t_eval", "t_total"};
  const uint64_t n = r.u64();
  std::vector<IterationMetrics> rows;
  for (uint64_t i = 0; i < n; ++i) {
    const std::string csv = r.str();
    r.str();  // the JSON text of the same values
    try {
      rows.push_back(metrics_from_csv_row(csv, kFt3Columns));
    } catch (const std::runtime_error& e) {
      throw std::runtime_error("trainer state: DIA_FT3 " + std::string(e.what()));
    }
  }
  return rows;
}

}  // namespace

std::vector<uint8_t> encode_trainer_state(const TrainerState& s) {
  ByteWriter w;
  w.u64(kMagicFt5);
  w.i64(s.itr);
  w.i64(s.env_steps);
  w.u64(s.session_counter);
  for (const auto* g : {&s.ppo_rng, &s.q_rng, &s.vk_rng, &s.gauss_rng}) w.rng(*g);
  w.f64(s.scaler.mean);
  w.f64(s.scaler.var);
  w.f64(s.scaler.count);
  w.f64s(s.scaler.ret);
  w.adam(s.actor_opt);
  w.adam(s.value_opt);
  w.u64(s.q_opt.size());
  for (const auto& o : s.q_opt) w.adam(o);
  w.u64(s.has_vk_opt ? 1 : 0);
  if (s.has_vk_opt) w.adam(s.vk_opt);
  w.sched(s.actor_sched);
  w.sched(s.critic_sched);
  w.u64(s.envs_started ? 1 : 0);
  w.f32s(s.carry_obs_raw);
  w.f32s(as_floats(s.carry_done));
  // The metric rows, as numbers under the table's column names (a state written before a
  // metric was added reads back with that metric NaN).
  const auto& columns = metric_columns();
  w.u64(columns.size());
  for (const auto& c : columns) w.str(c.name);
  w.u64(s.rows.size());
  for (const auto& r : s.rows) {
    std::vector<double> v;
    for (const auto& c : columns) v.push_back(c.get(r));
    w.f64s(v);
  }
  w.u64(s.q_replay.size());
  for (const auto& q : s.q_replay) {
    w.i64(q.n_steps);
    w.i64(q.n_envs);
    for (const auto* v : {&q.obs, &q.actions, &q.rewards, &q.last_obs, &q.final_obs}) w.f32s(*v);
    for (const auto* v : {&q.dones, &q.terminated, &q.truncated}) w.f32s(as_floats(*v));
  }
  w.str(s.env_state);
  // DIA_FT5: the authors' recipe's a' sampler, Q and V_k schedules, noise-control stream.
  w.u64(s.next_action_counter);
  w.sched(s.q_sched);
  w.sched(s.vk_sched);
  w.rng(s.noise_rng);
  return w.bytes();
}

TrainerState decode_trainer_state(const std::vector<uint8_t>& payload) {
  ByteReader r(payload);
  const uint64_t magic = r.u64();
  if (magic == kMagicFt1)
    throw std::runtime_error("trainer state: format DIA_FT1 (written by an older dia, without the "
                             "environments' state) cannot be resumed by this version; restart the run");
  if (magic == kMagicFt2)
    throw std::runtime_error("trainer state: format DIA_FT2 (written by an older dia, without the Q "
                             "replay) cannot be resumed by this version; restart the run");
  if (magic != kMagicFt5 && magic != kMagicFt4 && magic != kMagicFt3)
    throw std::runtime_error("trainer state: bad magic (not a DIA_FT3, DIA_FT4 or DIA_FT5 state file)");
  TrainerState s;
  s.itr = r.i64();
  if (s.itr < 0 || s.itr > std::numeric_limits<int>::max())
    throw std::runtime_error("trainer state: iteration " + std::to_string(s.itr) + " out of range");
  s.env_steps = r.i64();
  s.session_counter = r.u64();
  for (auto* g : {&s.ppo_rng, &s.q_rng, &s.vk_rng, &s.gauss_rng}) *g = r.rng();
  s.scaler.mean = r.f64();
  s.scaler.var = r.f64();
  s.scaler.count = r.f64();
  s.scaler.ret = r.f64s();
  s.actor_opt = r.adam();
  s.value_opt = r.adam();
  const uint64_t nq = r.u64();
  // Each optimiser state takes at least a few bytes, so a count beyond the input is corrupt.
  if (nq > payload.size()) throw std::runtime_error("trainer state: " + std::to_string(nq) + " Q heads");
  for (uint64_t i = 0; i < nq; ++i) s.q_opt.push_back(r.adam());
  s.has_vk_opt = r.u64() != 0;
  if (s.has_vk_opt) s.vk_opt = r.adam();
  s.actor_sched = r.sched();
  s.critic_sched = r.sched();
  s.envs_started = r.u64() != 0;
  s.carry_obs_raw = r.f32s();
  s.carry_done = as_flags(r.f32s());
  s.rows = magic == kMagicFt3 ? read_rows_ft3(r) : read_rows(r);
  const uint64_t n_replay = r.u64();
  for (uint64_t i = 0; i < n_replay; ++i) {
    QReplayItem q;
    const int64_t n_steps = r.i64(), n_envs = r.i64();
    if (n_steps < 0 || n_envs < 0 || n_steps > (1 << 24) || n_envs > (1 << 24))
      throw std::runtime_error("trainer state: a replayed Q iteration has " + std::to_string(n_steps) + " steps of " +
                               std::to_string(n_envs) + " envs");
    q.n_steps = static_cast<int>(n_steps);
    q.n_envs = static_cast<int>(n_envs);
    for (auto* v : {&q.obs, &q.actions, &q.rewards, &q.last_obs, &q.final_obs}) *v = r.f32s();
    for (auto* v : {&q.dones, &q.terminated, &q.truncated}) *v = as_flags(r.f32s());
    const size_t B = static_cast<size_t>(q.n_steps) * q.n_envs;
    if (q.rewards.size() != B || q.dones.size() != B || q.terminated.size() != B || q.truncated.size() != B)
      throw std::runtime_error("trainer state: a replayed Q iteration has inconsistent sizes");
    s.q_replay.push_back(std::move(q));
  }
  s.env_state = r.str();
  if (magic == kMagicFt5) {
    s.has_authors_state = true;
    s.next_action_counter = r.u64();
    s.q_sched = r.sched();
    s.vk_sched = r.sched();
    s.noise_rng = r.rng();
  }
  if (!r.at_end()) throw std::runtime_error("trainer state: trailing bytes");
  return s;
}

}  // namespace dia::finetune
