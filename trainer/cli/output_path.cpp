#include "trainer/cli/output_path.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <system_error>

namespace dia::cli {

void prepare_output_file(const std::string& option, const std::string& path) {
  namespace fs = std::filesystem;
  const auto refuse = [&](const std::string& why) {
    throw std::runtime_error(option + " " + (path.empty() ? "''" : path) + ": " + why);
  };
  if (path.empty()) refuse("an empty path; give a file name");
  std::error_code ec;
  if (fs::is_directory(path, ec)) refuse("is a directory; give a file name");
  const fs::path parent = fs::path(path).parent_path();
  const fs::path dir = parent.empty() ? fs::path(".") : parent;
  if (!fs::is_directory(dir, ec)) {
    fs::create_directories(dir, ec);
    if (ec) refuse("cannot create the directory " + dir.string() + ": " + ec.message());
  }
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    refuse("the directory " + dir.string() + " is not writable: " + std::strerror(errno));
}

void prepare_plot_file(const std::string& option, const std::string& path) {
  if (path.find('\'') != std::string::npos)
    throw std::runtime_error(option + " " + path + ": a plot's path must not contain a quote (gnuplot's script "
                             "holds it in quotes)");
  prepare_output_file(option, path);
}

}  // namespace dia::cli
