// YAML configuration with DPPO's key names (SPEC preamble), command-line overrides and
// strict validation, shared by `dia pretrain` and `dia finetune`.
//
// Validation by use: the program reads every key it understands through a typed getter
// that states the type, the default and the allowed range; the getter marks the key as
// used. After reading, check_all_used() rejects whatever the file or the overrides
// contained that nothing read, so a misspelt key is an error instead of a silent default.
// Every error names the key (dotted path) and where its value came from: the file, or the
// command line for a key that a key=value override set (the user typed it there, and a
// file may be one the program wrote, as `dia demo` writes its embedded config); an unknown
// key also gets the nearest known key as a suggestion. A key given twice in one mapping is
// an error (yaml-cpp itself accepts it), naming both lines.
#pragma once

#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

namespace dia::config {

struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Inclusive bounds unless marked exclusive; unset = unbounded.
struct Range {
  std::optional<double> min, max;
  bool min_exclusive = false, max_exclusive = false;
  static Range at_least(double v) { return {v, std::nullopt, false, false}; }
  static Range positive() { return {0.0, std::nullopt, true, false}; }
  static Range closed(double lo, double hi) { return {lo, hi, false, false}; }
  static Range unit_open_right() { return {0.0, 1.0, false, true}; }  // [0, 1)
};

class Config {
 public:
  Config() = default;
  // Loads a YAML file (must be a mapping at the top) and applies "a.b.c=value" overrides
  // in order. The value is parsed as YAML, so "model.network.mlp_dims=[256,256,256]" works.
  static Config from_file(const std::string& path, const std::vector<std::string>& overrides = {});
  static Config from_string(const std::string& yaml, const std::vector<std::string>& overrides = {},
                            const std::string& source = "<config>");
  void apply_override(const std::string& key_eq_value);  // throws ConfigError

  bool has(const std::string& key) const;  // present and not null

  // Typed getters. Without a default a missing key is an error.
  double get_double(const std::string& key, std::optional<double> def = std::nullopt, Range r = {});
  int64_t get_int(const std::string& key, std::optional<int64_t> def = std::nullopt, Range r = {});
  bool get_bool(const std::string& key, std::optional<bool> def = std::nullopt);
  // choices: when non-empty the value must be one of them.
  std::string get_string(const std::string& key, std::optional<std::string> def = std::nullopt,
                         const std::vector<std::string>& choices = {});
  std::vector<int64_t> get_int_list(const std::string& key, std::optional<std::vector<int64_t>> def = std::nullopt,
                                    Range element = {});
  std::vector<double> get_double_list(const std::string& key, std::optional<std::vector<double>> def = std::nullopt,
                                      Range element = {});
  std::vector<std::string> get_string_list(const std::string& key,
                                           std::optional<std::vector<std::string>> def = std::nullopt);
  // Missing or null -> nullopt (e.g. final_action_clip_value: null).
  std::optional<double> get_optional_double(const std::string& key, Range r = {});

  // Accept a key or a whole subtree without reading it (DPPO files carry hydra/wandb
  // blocks and _target_ entries that mean nothing here).
  void ignore(const std::string& key_or_prefix);

  // Throws ConfigError naming every key present but never read or ignored.
  void check_all_used() const;
  std::vector<std::string> unused_keys() const;

  // The effective configuration as YAML, for checkpoint metadata and a run's config.yaml:
  // file + overrides + every default a getter applied so far (a getter that falls back to
  // its default records it in the tree), so after the program read its keys the dump
  // states every value it used.
  std::string dump() const;
  const std::string& source() const { return source_; }
  // Throws the ConfigError of a key whose value is refused: "<where>: key '<key>': <what>",
  // where is the file or the command-line override that set it.
  [[noreturn]] void fail(const std::string& key, const std::string& what) const;

 private:
  YAML::Node lookup(const std::string& key) const;  // Null-type node when absent
  void record_default(const std::string& key, const YAML::Node& value);
  // The override ("key=value" as typed) that last set `key` or a mapping above it; null
  // when the value is the file's.
  const std::string* override_of(const std::string& key) const;
  YAML::Node root_;
  std::string source_;
  std::vector<std::pair<std::string, std::string>> overrides_;  // (key, "key=value"), in order
  mutable std::set<std::string> used_;
  std::vector<std::string> ignored_;
};

}  // namespace dia::config
