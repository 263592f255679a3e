// One rule for every file a dia command writes (docs/RELIABILITY.md, "Output paths"). The
// commands call these first, before any input is read or any work is done, so a path that
// cannot be written costs nothing (`dia eval --paths-png` used to find out after its
// rollouts). Missing directories on the way are created, as `mkdir -p`: `dia demos` always
// did, as do run directories, and the README's commands write into data/ and runs/.
#pragma once

#include <string>

namespace dia::cli {

// Creates the missing directories of `path` and checks that the file can be written there:
// `path` is not empty and not a directory, and its directory is writable. Otherwise throws
// std::runtime_error naming `option` and `path`.
void prepare_output_file(const std::string& option, const std::string& path);

// The same for a PNG drawn by gnuplot, whose script holds the path in single quotes: no
// quote in it either.
void prepare_plot_file(const std::string& option, const std::string& path);

}  // namespace dia::cli
