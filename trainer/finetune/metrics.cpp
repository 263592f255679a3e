#include "trainer/finetune/metrics.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace dia::finetune {

namespace {

using M = IterationMetrics;
MetricColumn col(const char* name, int M::*f) { return MetricColumn{name, f, nullptr, nullptr, false}; }
MetricColumn col(const char* name, long long M::*f) { return MetricColumn{name, nullptr, f, nullptr, false}; }
MetricColumn col(const char* name, double M::*f) { return MetricColumn{name, nullptr, nullptr, f, false}; }
MetricColumn timing(const char* name, double M::*f) { return MetricColumn{name, nullptr, nullptr, f, true}; }

// The table. The order is the file order of metrics.csv / metrics.jsonl (scripts and plots
// read columns by name, bench/ and tests/train_abi/parity_cli.sh also by position: append
// new metrics before the wall times, which stay last).
const std::vector<MetricColumn> kColumns = {
    col("itr", &M::itr),
    col("env_steps", &M::env_steps),
    col("train_return", &M::train_return),
    col("train_success", &M::train_success),
    col("train_time_to_success", &M::train_time_to_success),
    col("train_episodes", &M::train_episodes),
    col("eval_return", &M::eval_return),
    col("eval_success", &M::eval_success),
    col("approx_kl", &M::approx_kl),
    col("clipfrac", &M::clipfrac),
    col("ratio", &M::ratio),
    col("pg_loss", &M::pg_loss),
    col("v_loss", &M::v_loss),
    col("explained_variance", &M::explained_variance),
    col("adv_out_std", &M::adv_out_std),
    col("adv_in_std", &M::adv_in_std),
    col("c_b", &M::c_b),
    col("adv_in_out_corr", &M::adv_in_out_corr),
    col("q_return_corr", &M::q_return_corr),
    col("q_sd_ratio", &M::q_sd_ratio),
    col("q_loss", &M::q_loss),
    col("vk_loss", &M::vk_loss),
    col("minibatches", &M::minibatches),
    col("actor_lr", &M::actor_lr),
    col("critic_lr", &M::critic_lr),
    timing("t_rollout", &M::t_rollout),
    timing("t_advantage", &M::t_advantage),
    timing("t_update", &M::t_update),
    timing("t_critics", &M::t_critics),
    timing("t_eval", &M::t_eval),
    timing("t_total", &M::t_total),
};

// {"name":value,... over the columns that pass keep (no closing brace).
template <class Keep>
std::string json_fields(const M& m, Keep keep) {
  std::string s;
  for (const auto& c : kColumns) {
    if (!keep(c)) continue;
    s += s.empty() ? "{\"" : ",\"";
    s += c.name;
    s += "\":";
    s += c.json(m);
  }
  return s;
}

const MetricColumn& column_or_throw(const std::string& name) {
  const MetricColumn* c = find_metric(name);
  if (!c) throw std::out_of_range("no metric called '" + name + "'");
  return *c;
}

}  // namespace

double MetricColumn::get(const M& m) const {
  if (i32) return m.*i32;
  if (i64) return static_cast<double>(m.*i64);
  return m.*real;
}
void MetricColumn::set(M& m, double v) const {
  if (real) {
    m.*real = v;
    return;
  }
  // An integer column takes only an integer in its type's range: casting NaN, a fraction's
  // overflow or 1e300 to int is undefined behaviour (a corrupt trainer state must not get there).
  const double limit = i32 ? 2147483647.0 : 9007199254740992.0;  // int; 2^53 for long long
  if (!(std::fabs(v) <= limit) || v != std::trunc(v))
    throw std::invalid_argument(std::string("metric ") + name + ": " + format_real(v) + " is not an integer");
  if (i32) m.*i32 = static_cast<int>(v);
  else m.*i64 = static_cast<long long>(v);
}
std::string MetricColumn::csv(const M& m) const {
  if (i32) return std::to_string(m.*i32);
  if (i64) return std::to_string(m.*i64);
  return format_real(m.*real);
}
std::string MetricColumn::json(const M& m) const {
  if (real) return json_real(m.*real);
  return csv(m);
}

std::string format_real(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "Infinity" : "-Infinity";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}
std::string json_real(double v) { return std::isfinite(v) ? format_real(v) : "null"; }

const std::vector<MetricColumn>& metric_columns() { return kColumns; }

const MetricColumn* find_metric(const std::string& name) {
  for (const auto& c : kColumns)
    if (name == c.name) return &c;
  return nullptr;
}

std::vector<std::string> metric_names_without_times() {
  std::vector<std::string> v;
  for (const auto& c : kColumns)
    if (!c.wall_time) v.push_back(c.name);
  return v;
}

std::string M::csv_header() {
  std::string s;
  for (const auto& c : kColumns) (s += s.empty() ? "" : ",") += c.name;
  return s;
}
std::string M::csv_row() const {
  std::string s;
  for (const auto& c : kColumns) {
    if (&c != &kColumns.front()) s += ",";
    s += c.csv(*this);
  }
  return s;
}
// Kept unclosed (no "}") as it always was: it is compared, never parsed.
std::string M::json_without_times() const {
  return json_fields(*this, [](const MetricColumn& c) { return !c.wall_time; });
}
std::string M::json() const {
  return json_fields(*this, [](const MetricColumn&) { return true; }) + "}";
}
double metric(const M& m, const std::string& name) { return column_or_throw(name).get(m); }
void set_metric(M& m, const std::string& name, double value) { column_or_throw(name).set(m, value); }

IterationMetrics metrics_from_csv_row(const std::string& row, const std::vector<std::string>& header) {
  std::vector<std::string> cells;
  std::stringstream ss(row);
  for (std::string cell; std::getline(ss, cell, ',');) cells.push_back(cell);
  if (cells.size() != header.size())
    throw std::runtime_error("metrics row has " + std::to_string(cells.size()) + " cells, its header " +
                             std::to_string(header.size()));
  IterationMetrics m;
  for (size_t i = 0; i < cells.size(); ++i) {
    const MetricColumn* c = find_metric(header[i]);
    if (!c) throw std::runtime_error("metrics row: unknown column '" + header[i] + "'");
    double v;
    try {
      size_t used = 0;
      v = cells[i] == "NaN" ? std::numeric_limits<double>::quiet_NaN() : std::stod(cells[i], &used);
      if (cells[i] != "NaN" && used != cells[i].size()) throw std::invalid_argument("trailing characters");
    } catch (const std::exception&) {
      throw std::runtime_error("metrics row: column " + header[i] + ": not a number: '" + cells[i] + "'");
    }
    try {
      c->set(m, v);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error("metrics row: " + std::string(e.what()));
    }
  }
  return m;
}

}  // namespace dia::finetune
