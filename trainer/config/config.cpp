#include "trainer/config/config.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace dia::config {
namespace {

std::vector<std::string> split_key(const std::string& key) {
  std::vector<std::string> parts;
  std::string cur;
  for (char c : key) {
    if (c == '.') {
      parts.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  parts.push_back(cur);
  for (const auto& p : parts)
    if (p.empty()) throw ConfigError("malformed key '" + key + "' (empty component)");
  return parts;
}

std::string scalar_text(const YAML::Node& n) {
  if (n.IsScalar()) return n.Scalar();
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

std::string range_text(const Range& r) {
  std::ostringstream s;
  s << (r.min ? (r.min_exclusive ? "(" : "[") : "(");
  if (r.min) s << *r.min; else s << "-inf";
  s << ", ";
  if (r.max) s << *r.max; else s << "inf";
  s << (r.max ? (r.max_exclusive ? ")" : "]") : ")");
  return s.str();
}

bool in_range(double v, const Range& r) {
  if (r.min && (r.min_exclusive ? !(v > *r.min) : !(v >= *r.min))) return false;
  if (r.max && (r.max_exclusive ? !(v < *r.max) : !(v <= *r.max))) return false;
  return true;
}

}  // namespace

Config Config::from_file(const std::string& path, const std::vector<std::string>& overrides) {
  std::ifstream f(path);
  if (!f) throw ConfigError("cannot open config file '" + path + "'");
  std::stringstream ss;
  ss << f.rdbuf();
  return from_string(ss.str(), overrides, path);
}

Config Config::from_string(const std::string& yaml, const std::vector<std::string>& overrides,
                           const std::string& source) {
  Config c;
  c.source_ = source;
  try {
    c.root_ = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source + ": YAML syntax error: " + e.what());
  }
  if (c.root_.IsNull()) c.root_ = YAML::Node(YAML::NodeType::Map);
  if (!c.root_.IsMap()) throw ConfigError(source + ": the top level must be a mapping of keys");
  for (const auto& o : overrides) c.apply_override(o);
  return c;
}

void Config::apply_override(const std::string& kv) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ConfigError("override '" + kv + "' must have the form key.sub=value");
  const std::string key = kv.substr(0, eq);
  const std::string text = kv.substr(eq + 1);
  std::vector<std::string> parts;
  try {
    parts = split_key(key);
  } catch (const ConfigError& e) {
    throw ConfigError("override '" + kv + "': " + e.what());
  }
  YAML::Node value;
  try {
    value = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError("override '" + kv + "': value is not valid YAML: " + e.what());
  }
  YAML::Node cur;
  cur.reset(root_);
  std::string path;
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    path += (i ? "." : "") + parts[i];
    YAML::Node next = cur[parts[i]];
    if (!next.IsDefined() || next.IsNull()) {
      cur[parts[i]] = YAML::Node(YAML::NodeType::Map);
      next.reset(cur[parts[i]]);
    } else if (!next.IsMap()) {
      throw ConfigError("override '" + kv + "': '" + path + "' is a value, not a mapping");
    }
    cur.reset(next);
  }
  if (cur[parts.back()].IsMap())
    throw ConfigError("override '" + kv + "': '" + key + "' is a mapping; override its keys instead");
  cur[parts.back()] = value;
}

YAML::Node Config::lookup(const std::string& key) const {
  const auto parts = split_key(key);
  YAML::Node cur;
  cur.reset(root_);
  for (const auto& p : parts) {
    if (!cur.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    const YAML::Node& ccur = cur;  // const access: never inserts
    YAML::Node next = ccur[p];
    if (!next.IsDefined()) return YAML::Node(YAML::NodeType::Undefined);
    cur.reset(next);
  }
  return cur;
}

bool Config::has(const std::string& key) const {
  const YAML::Node n = lookup(key);
  return n.IsDefined() && !n.IsNull();
}

void Config::fail(const std::string& key, const std::string& what) const {
  throw ConfigError(source_ + ": key '" + key + "': " + what);
}

double Config::get_double(const std::string& key, std::optional<double> def, Range r) {
  used_.insert(key);
  const YAML::Node n = lookup(key);
  double v;
  if (!n.IsDefined() || n.IsNull()) {
    if (!def) fail(key, "missing (required)");
    v = *def;
  } else {
    if (!n.IsScalar()) fail(key, "expected a number, got '" + scalar_text(n) + "'");
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(key, "expected a number, got '" + n.Scalar() + "'");
    }
    if (!std::isfinite(v)) fail(key, "value must be finite, got '" + n.Scalar() + "'");
  }
  if (!in_range(v, r)) fail(key, "value " + scalar_text(n.IsDefined() && !n.IsNull() ? n : YAML::Node(v)) +
                                     " out of range " + range_text(r));
  return v;
}

int64_t Config::get_int(const std::string& key, std::optional<int64_t> def, Range r) {
  used_.insert(key);
  const YAML::Node n = lookup(key);
  int64_t v;
  if (!n.IsDefined() || n.IsNull()) {
    if (!def) fail(key, "missing (required)");
    v = *def;
  } else {
    if (!n.IsScalar()) fail(key, "expected an integer, got '" + scalar_text(n) + "'");
    try {
      v = n.as<int64_t>();
    } catch (const YAML::Exception&) {
      fail(key, "expected an integer, got '" + n.Scalar() + "'");
    }
  }
  if (!in_range(static_cast<double>(v), r))
    fail(key, "value " + std::to_string(v) + " out of range " + range_text(r));
  return v;
}

bool Config::get_bool(const std::string& key, std::optional<bool> def) {
  used_.insert(key);
  const YAML::Node n = lookup(key);
  if (!n.IsDefined() || n.IsNull()) {
    if (!def) fail(key, "missing (required)");
    return *def;
  }
  if (!n.IsScalar()) fail(key, "expected true or false, got '" + scalar_text(n) + "'");
  try {
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    fail(key, "expected true or false, got '" + n.Scalar() + "'");
  }
}

std::string Config::get_string(const std::string& key, std::optional<std::string> def,
                               const std::vector<std::string>& choices) {
  used_.insert(key);
  const YAML::Node n = lookup(key);
  std::string v;
  if (!n.IsDefined() || n.IsNull()) {
    if (!def) fail(key, "missing (required)");
    v = *def;
  } else {
    if (!n.IsScalar()) fail(key, "expected a string, got '" + scalar_text(n) + "'");
    v = n.Scalar();
  }
  if (!choices.empty()) {
    bool ok = false;
    std::string list;
    for (const auto& c : choices) {
      ok = ok || c == v;
      list += (list.empty() ? "" : ", ") + c;
    }
    if (!ok) fail(key, "'" + v + "' is not one of: " + list);
  }
  return v;
}

std::vector<int64_t> Config::get_int_list(const std::string& key, std::optional<std::vector<int64_t>> def,
                                          Range element) {
  used_.insert(key);
  const YAML::Node n = lookup(key);
  std::vector<int64_t> v;
  if (!n.IsDefined() || n.IsNull()) {
    if (!def) fail(key, "missing (required)");
    v = *def;
  } else {
    if (!n.IsSequence()) fail(key, "expected a list of integers like [512, 512], got '" + scalar_text(n) + "'");
    for (size_t i = 0; i < n.size(); ++i) {
      try {
        if (!n[i].IsScalar()) throw YAML::Exception(YAML::Mark::null_mark(), "");
        v.push_back(n[i].as<int64_t>());
      } catch (const YAML::Exception&) {
        fail(key, "element " + std::to_string(i) + " is not an integer: '" + scalar_text(n[i]) + "'");
      }
    }
  }
  for (size_t i = 0; i < v.size(); ++i)
    if (!in_range(static_cast<double>(v[i]), element))
      fail(key, "element " + std::to_string(i) + " = " + std::to_string(v[i]) + " out of range " +
                    range_text(element));
  return v;
}

std::vector<double> Config::get_double_list(const std::string& key, std::optional<std::vector<double>> def,
                                            Range element) {
  used_.insert(key);
  const YAML::Node n = lookup(key);
  std::vector<double> v;
  if (!n.IsDefined() || n.IsNull()) {
    if (!def) fail(key, "missing (required)");
    v = *def;
  } else {
    if (!n.IsSequence()) fail(key, "expected a list of numbers, got '" + scalar_text(n) + "'");
    for (size_t i = 0; i < n.size(); ++i) {
      try {
        if (!n[i].IsScalar()) throw YAML::Exception(YAML::Mark::null_mark(), "");
        v.push_back(n[i].as<double>());
      } catch (const YAML::Exception&) {
        fail(key, "element " + std::to_string(i) + " is not a number: '" + scalar_text(n[i]) + "'");
      }
    }
  }
  for (size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i]) || !in_range(v[i], element))
      fail(key, "element " + std::to_string(i) + " out of range " + range_text(element));
  return v;
}

std::vector<std::string> Config::get_string_list(const std::string& key,
                                                 std::optional<std::vector<std::string>> def) {
  used_.insert(key);
  const YAML::Node n = lookup(key);
  if (!n.IsDefined() || n.IsNull()) {
    if (!def) fail(key, "missing (required)");
    return *def;
  }
  if (!n.IsSequence()) fail(key, "expected a list of strings, got '" + scalar_text(n) + "'");
  std::vector<std::string> v;
  for (size_t i = 0; i < n.size(); ++i) {
    if (!n[i].IsScalar()) fail(key, "element " + std::to_string(i) + " is not a string");
    v.push_back(n[i].Scalar());
  }
  return v;
}

std::optional<double> Config::get_optional_double(const std::string& key, Range r) {
  const YAML::Node n = lookup(key);
  if (!n.IsDefined() || n.IsNull()) {
    used_.insert(key);
    return std::nullopt;
  }
  return get_double(key, std::nullopt, r);
}

void Config::ignore(const std::string& key_or_prefix) { ignored_.push_back(key_or_prefix); }

std::vector<std::string> Config::unused_keys() const {
  std::vector<std::string> out;
  auto covered = [&](const std::string& path) {
    if (used_.count(path)) return true;
    for (const auto& ig : ignored_)
      if (path == ig || path.compare(0, ig.size() + 1, ig + ".") == 0) return true;
    return false;
  };
  // Depth-first over mappings; anything that is not a mapping is a leaf value.
  std::vector<std::pair<std::string, YAML::Node>> stack;
  YAML::Node r;
  r.reset(root_);
  stack.emplace_back("", r);
  while (!stack.empty()) {
    auto [prefix, node] = stack.back();
    stack.pop_back();
    if (!prefix.empty() && covered(prefix)) continue;
    if (node.IsMap()) {
      for (auto it = node.begin(); it != node.end(); ++it) {
        const std::string k = it->first.as<std::string>();
        YAML::Node child;
        child.reset(it->second);
        stack.emplace_back(prefix.empty() ? k : prefix + "." + k, child);
      }
    } else if (!prefix.empty()) {
      out.push_back(prefix);
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

void Config::check_all_used() const {
  const auto unused = unused_keys();
  if (unused.empty()) return;
  std::string list;
  for (const auto& k : unused) list += (list.empty() ? "'" : ", '") + k + "'";
  throw ConfigError(source_ + ": unknown key" + (unused.size() > 1 ? "s " : " ") + list +
                    " (misspelt, or not used by this command)");
}

std::string Config::dump() const {
  YAML::Emitter e;
  e << root_;
  return std::string(e.c_str()) + "\n";
}

}  // namespace dia::config
