// One iteration's metrics and the one table that names them (issue 15, item 2).
//
// Adding a metric is two lines: its field in IterationMetrics (finetune.h) and its row in
// kColumns (metrics.cpp). The table's order is the column order of metrics.csv and the key order of
// metrics.jsonl; the trainer state stores the rows as numbers under these names, and tests
// read a metric by name (metric(m, name)), never by position.
#pragma once

#include <string>
#include <vector>

// IterationMetrics (the struct, one field per metric) is declared in finetune.h; its
// csv_header / csv_row / json / json_without_times are defined by the table here.
#include "trainer/finetune/finetune.h"

namespace dia::finetune {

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
