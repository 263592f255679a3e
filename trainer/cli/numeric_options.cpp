#include "trainer/cli/numeric_options.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>

namespace dia::cli {
namespace {

// Decimal digits with an optional leading '-': what a user types for an integer. No '+',
// spaces, exponents or fractions, so "1.5" and "1e3" are refused rather than truncated.
bool parse_integer(const std::string& s, bool* negative, uint64_t* magnitude) {
  size_t i = 0;
  *negative = !s.empty() && s[0] == '-';
  if (*negative) i = 1;
  if (i == s.size()) return false;
  uint64_t v = 0;
  for (; i < s.size(); ++i) {
    if (s[i] < '0' || s[i] > '9') return false;
    const uint64_t d = static_cast<uint64_t>(s[i] - '0');
    if (v > (std::numeric_limits<uint64_t>::max() - d) / 10) return false;  // beyond 2^64-1
    v = v * 10 + d;
  }
  *magnitude = v;
  return true;
}

std::string got(const std::string& what, const std::string& value) {
  return "expects " + what + ", got '" + value + "'";
}

// Integers in [lo, hi] (lo >= 0 here: every integer option of dia counts something).
CLI::Validator unsigned_in(uint64_t lo, uint64_t hi, const std::string& what, const std::string& desc) {
  return CLI::Validator(
      [lo, hi, what](std::string& s) -> std::string {
        bool negative = false;
        uint64_t v = 0;
        if (!parse_integer(s, &negative, &v) || (negative && v != 0) || v < lo || v > hi) return got(what, s);
        return "";
      },
      desc);
}

}  // namespace

constexpr uint64_t kIntMax = static_cast<uint64_t>(std::numeric_limits<int32_t>::max());

CLI::Validator positive_int() { return unsigned_in(1, kIntMax, "a positive integer", "POSITIVE"); }

CLI::Validator non_negative_int() { return unsigned_in(0, kIntMax, "a non-negative integer", "NON-NEGATIVE"); }

CLI::Validator int_from_to(int64_t lo, int64_t hi) {
  const std::string range = std::to_string(lo) + " to " + std::to_string(hi);
  return unsigned_in(static_cast<uint64_t>(lo), static_cast<uint64_t>(hi), "an integer from " + range, range);
}

CLI::Validator seed_value() {
  return unsigned_in(0, std::numeric_limits<uint64_t>::max(), "a non-negative integer below 2^64", "0 to 2^64-1");
}

CLI::Validator non_negative_number() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        char* end = nullptr;
        errno = 0;
        const double v = s.empty() ? -1 : std::strtod(s.c_str(), &end);
        if (s.empty() || end != s.c_str() + s.size() || errno != 0 || !std::isfinite(v) || v < 0)
          return got("a non-negative number", s);
        return "";
      },
      "NON-NEGATIVE");
}

}  // namespace dia::cli
