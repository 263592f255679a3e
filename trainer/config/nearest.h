// The nearest of a set of names to a misspelt one, for "did you mean ...?" in the errors of
// the dia program (unknown subcommands and options) and of configs (unknown keys).
#pragma once

#include <string>
#include <vector>

namespace dia::config {

// Levenshtein distance (insertions, deletions, substitutions), case-sensitive.
size_t edit_distance(const std::string& a, const std::string& b);

// The candidate closest to `word`, or "" when none is close enough to be a likely typo:
// at most 2 edits, and at most a third of the longer name (so "x" does not suggest "seed").
// A candidate that starts with `word` (an abbreviation, "fine" for "finetune") also counts.
// Ties go to the first candidate.
std::string nearest(const std::string& word, const std::vector<std::string>& candidates);

// " (did you mean 'X'?)" for the nearest candidate, or "" when there is none.
std::string did_you_mean(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace dia::config
