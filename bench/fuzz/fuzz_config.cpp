// libFuzzer harness: the YAML config loader (trainer/config/config.cpp). The input is
// split at the first NUL: YAML text, then newline-separated "key=value" overrides. Every
// mapping key found is read through each typed getter (the way the commands read them),
// then check_all_used() and dump(), and the dump must load again (duplicate-key check
// included). Failure = a crash, a sanitizer report, or an exception other than
// ConfigError / yaml-cpp's, or a dump that does not load back.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "trainer/config/config.h"

namespace {
void keys_of(const YAML::Node& n, const std::string& prefix, std::vector<std::string>& out, int depth) {
  if (depth > 8 || !n.IsMap()) return;
  for (auto it = n.begin(); it != n.end(); ++it) {
    if (!it->first.IsScalar()) continue;
    const std::string k = prefix.empty() ? it->first.Scalar() : prefix + "." + it->first.Scalar();
    out.push_back(k);
    keys_of(it->second, k, out, depth + 1);
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string in(reinterpret_cast<const char*>(data), size);
  const size_t nul = in.find('\0');
  const std::string yaml = in.substr(0, nul);
  std::vector<std::string> overrides;
  if (nul != std::string::npos) {
    std::string rest = in.substr(nul + 1), cur;
    for (char c : rest) {
      if (c == '\n') {
        overrides.push_back(cur);
        cur.clear();
      } else {
        cur += c;
      }
    }
    if (!cur.empty()) overrides.push_back(cur);
  }
  using dia::config::Config;
  std::string dumped;
  try {
    Config c = Config::from_string(yaml, overrides, "fuzz.yaml");
    std::vector<std::string> keys;
    keys_of(YAML::Load(c.dump()), "", keys, 0);
    for (const auto& k : keys) {
      try { c.get_double(k, 0.5); } catch (const dia::config::ConfigError&) {}
      try { c.get_int(k, 1); } catch (const dia::config::ConfigError&) {}
      try { c.get_bool(k, true); } catch (const dia::config::ConfigError&) {}
      try { c.get_string(k, std::string("x")); } catch (const dia::config::ConfigError&) {}
      try { c.get_int_list(k, std::vector<int64_t>{1}); } catch (const dia::config::ConfigError&) {}
      try { c.get_double_list(k, std::vector<double>{1.0}); } catch (const dia::config::ConfigError&) {}
      try { c.get_string_list(k, std::vector<std::string>{"a"}); } catch (const dia::config::ConfigError&) {}
      try { c.get_optional_double(k); } catch (const dia::config::ConfigError&) {}
    }
    try { c.check_all_used(); } catch (const dia::config::ConfigError&) {}
    dumped = c.dump();
  } catch (const dia::config::ConfigError&) {
    return 0;
  } catch (const YAML::Exception&) {
    return 0;
  }
  try {
    Config::from_string(dumped, {}, "dump");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "the dump of a loaded config does not load back: %s\n---\n%s\n", e.what(), dumped.c_str());
    std::abort();
  }
  return 0;
}
