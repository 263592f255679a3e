// What the dia program says about a command line it does not understand: the word it did
// not understand, and the nearest command or option when one is close (CLI11 alone said
// "A subcommand is required" for `dia --bogus` and `dia frobnicate` alike, and listed an
// unknown option together with its value). docs/RELIABILITY.md, "Other commands".
#pragma once

#include <string>

#include <CLI/CLI.hpp>

namespace dia::cli {

// Before parsing: the first argument must be a command or one of the program's own
// options (--help, --version). Returns the error to print, or "" when it is one.
std::string check_command_word(const CLI::App& app, int argc, char** argv);

// After CLI11 refused what a command was given: names the unknown options (with the
// nearest of that command's options) or, when there are none, the stray words.
std::string explain_extras(const CLI::App& app, const CLI::ExtrasError& e);

// "a command is required: demo, pretrain, ..." for `dia` alone.
std::string explain_missing_command(const CLI::App& app);

}  // namespace dia::cli
