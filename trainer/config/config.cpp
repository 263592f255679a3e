#include "trainer/config/config.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <sstream>

#include "trainer/config/nearest.h"

namespace dia::config {
namespace {

constexpr const char* kMissingRequired = "missing (required)";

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

// YAML text is Unicode (YAML 1.2, 5.2); yaml-cpp reads bytes that are not UTF-8 but its
// emitter re-encodes them, so dump() would not give back the same keys and values (found by
// bench/fuzz: a key with 0xFF bytes came back as another key). Refused with the offset.
void check_utf8(const std::string& s, const std::string& what) {
  size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    size_t n = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
    bool ok = n > 0 && i + n <= s.size();
    uint32_t cp = n == 1 ? c : n == 2 ? (c & 0x1Fu) : n == 3 ? (c & 0x0Fu) : (c & 0x07u);
    for (size_t k = 1; ok && k < n; ++k) {
      const auto d = static_cast<unsigned char>(s[i + k]);
      ok = (d >> 6) == 0x2;
      cp = (cp << 6) | (d & 0x3Fu);
    }
    // Overlong forms, surrogates and values beyond U+10FFFF are not UTF-8 either.
    if (ok && ((n == 2 && cp < 0x80) || (n == 3 && cp < 0x800) || (n == 4 && cp < 0x10000) ||
               (cp >= 0xD800 && cp <= 0xDFFF) || cp > 0x10FFFF))
      ok = false;
    if (!ok) throw ConfigError(what + ": not valid UTF-8 at byte " + std::to_string(i));
    // YAML's printable set (1.2, 5.1): no C0 control character but tab, LF and CR, no DEL.
    // A NUL or an escape such as "\x01" inside a key made dump() emit text that did not
    // load back (found by bench/fuzz).
    if (n == 1 && ((c < 0x20 && c != '\t' && c != '\n' && c != '\r') || c == 0x7F))
      throw ConfigError(what + ": control character 0x" + "0123456789abcdef"[c >> 4] + "0123456789abcdef"[c & 15] +
                        " at byte " + std::to_string(i));
    i += n;
  }
}

// yaml-cpp keeps every entry of a mapping with a repeated key (lookups then see only one
// of them), so a duplicate is found by walking the parsed tree. Keys are compared as
// written (scalars); the message names the dotted path and both lines.
// Also checks every scalar (key or value) after parsing: a double-quoted "\xFF" escape
// decodes to a byte that is not UTF-8 although the text was (found by bench/fuzz).
void check_no_duplicate_keys(const YAML::Node& node, const std::string& prefix, const std::string& source) {
  if (node.IsScalar()) {
    check_utf8(node.Scalar(), source + ": value of '" + prefix + "'");
  } else if (node.IsMap()) {
    std::vector<std::pair<std::string, int>> seen;
    for (auto it = node.begin(); it != node.end(); ++it) {
      const std::string k = it->first.IsScalar() ? it->first.Scalar() : scalar_text(it->first);
      const int line = it->first.Mark().line + 1;
      check_utf8(k, source + ": a key under '" + prefix + "' (line " + std::to_string(line) + ")");
      for (const auto& [sk, sline] : seen)
        if (sk == k)
          throw ConfigError(source + ": duplicate key '" + (prefix.empty() ? k : prefix + "." + k) + "' (lines " +
                            std::to_string(sline) + " and " + std::to_string(line) + "); give each key once");
      seen.emplace_back(k, line);
      check_no_duplicate_keys(it->second, prefix.empty() ? k : prefix + "." + k, source);
    }
  } else if (node.IsSequence()) {
    for (size_t i = 0; i < node.size(); ++i)
      check_no_duplicate_keys(node[i], prefix + "[" + std::to_string(i) + "]", source);
  }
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
  check_utf8(yaml, source);
  try {
    c.root_ = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source + ": YAML syntax error: " + e.what());
  }
  if (c.root_.IsNull()) c.root_ = YAML::Node(YAML::NodeType::Map);
  if (!c.root_.IsMap()) throw ConfigError(source + ": the top level must be a mapping of keys");
  check_no_duplicate_keys(c.root_, "", source);
  for (const auto& o : overrides) c.apply_override(o);
  return c;
}

void Config::apply_override(const std::string& kv) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ConfigError("override '" + kv + "' must have the form key.sub=value");
  check_utf8(kv, "override");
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
  check_no_duplicate_keys(value, key, "override '" + key + "'");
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
  overrides_.emplace_back(key, kv);
}

const std::string* Config::override_of(const std::string& key) const {
  for (auto it = overrides_.rbegin(); it != overrides_.rend(); ++it)
    if (key == it->first || key.compare(0, it->first.size() + 1, it->first + ".") == 0) return &it->second;
  return nullptr;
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
  if (const std::string* kv = override_of(key))
    throw ConfigError("command line: override '" + *kv + "': key '" + key + "': " + what);
  std::string msg = source_ + ": key '" + key + "': " + what;
  if (what == kMissingRequired) {
    // A required key that is absent is most often one misspelt in the file or in an
    // override: name the nearest key that was given and that nothing has read yet.
    const std::string near = nearest(key, unused_keys());
    if (const std::string* kv = near.empty() ? nullptr : override_of(near))
      msg += " (did you mean '" + key + "'? the command line gives '" + near + "' in override '" + *kv + "')";
    else if (!near.empty())
      msg += " (did you mean '" + key + "'? " + source_ + " gives '" + near + "')";
  }
  throw ConfigError(msg);
}

double Config::get_double(const std::string& key, std::optional<double> def, Range r) {
  used_.insert(key);
  const YAML::Node n = lookup(key);
  double v;
  if (!n.IsDefined() || n.IsNull()) {
    if (!def) fail(key, kMissingRequired);
    v = *def;
    record_default(key, YAML::Node(v));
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
    if (!def) fail(key, kMissingRequired);
    v = *def;
    record_default(key, YAML::Node(v));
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
    if (!def) fail(key, kMissingRequired);
    record_default(key, YAML::Node(*def));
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
    if (!def) fail(key, kMissingRequired);
    v = *def;
    record_default(key, YAML::Node(v));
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
    if (!def) fail(key, kMissingRequired);
    v = *def;
    record_default(key, YAML::Node(v));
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
    if (!def) fail(key, kMissingRequired);
    v = *def;
    record_default(key, YAML::Node(v));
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
    if (!def) fail(key, kMissingRequired);
    record_default(key, YAML::Node(*def));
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
    if (!n.IsDefined()) record_default(key, YAML::Node(YAML::NodeType::Null));
    return std::nullopt;
  }
  return get_double(key, std::nullopt, r);
}

void Config::record_default(const std::string& key, const YAML::Node& value) {
  // Only where the path is (or can become) mappings; a key under a scalar was reported as
  // unknown by check_all_used instead.
  const auto parts = split_key(key);
  YAML::Node cur;
  cur.reset(root_);
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    YAML::Node next = cur[parts[i]];  // as apply_override: non-const access, then assign
    if (!next.IsDefined() || next.IsNull()) {
      cur[parts[i]] = YAML::Node(YAML::NodeType::Map);
      next.reset(cur[parts[i]]);
    } else if (!next.IsMap()) {
      return;
    }
    cur.reset(next);
  }
  cur[parts.back()] = value;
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
  // Every key a getter asked for, present or not, is one this command understands.
  const std::vector<std::string> known(used_.begin(), used_.end());
  std::string from_file, from_command_line;
  int n_file = 0, n_command_line = 0;
  for (const auto& k : unused) {
    const std::string* kv = override_of(k);
    std::string& list = kv ? from_command_line : from_file;
    ++(kv ? n_command_line : n_file);
    list += (list.empty() ? "'" : ", '") + k + "'" + (kv ? " in override '" + *kv + "'" : "") +
            did_you_mean(k, known);
  }
  std::string msg;
  if (n_command_line)
    msg = "command line: unknown key" + std::string(n_command_line > 1 ? "s " : " ") + from_command_line;
  if (n_file)
    msg += (msg.empty() ? "" : "; ") + source_ + ": unknown key" + (n_file > 1 ? "s " : " ") + from_file;
  throw ConfigError(msg + " (misspelt, or not used by this command)");
}

std::string Config::dump() const {
  YAML::Emitter e;
  e << root_;
  return std::string(e.c_str()) + "\n";
}

}  // namespace dia::config
