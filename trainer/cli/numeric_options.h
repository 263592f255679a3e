// Validators for the numeric options of the dia program. Each error says what the option
// accepts and what it got ("--episodes: expects a positive integer, got '0'"); CLI11's own
// PositiveNumber printed "Value 0 not in range 0.000000 to 1797...(300 digits)", the same
// for 0, -1 and a word (docs/RELIABILITY.md, "Other commands"). The value is checked as
// text before CLI11 converts it, so a fraction or a word never reaches an integer option.
#pragma once

#include <cstdint>

#include <CLI/CLI.hpp>

namespace dia::cli {

CLI::Validator positive_int();         // 1 .. 2^31-1: "a positive integer"
CLI::Validator non_negative_int();     // 0 .. 2^31-1: "a non-negative integer"
CLI::Validator int_from_to(int64_t lo, int64_t hi);  // 0 <= LO <= HI: "an integer from LO to HI"
CLI::Validator seed_value();           // 0 .. 2^64-1: "a non-negative integer below 2^64"
CLI::Validator non_negative_number();  // finite, >= 0: "a non-negative number"

}  // namespace dia::cli
