#include "trainer/cli/python_tool.h"

#include <spawn.h>
#include <stdlib.h>
#include <sys/wait.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>

extern char** environ;

namespace dia::cli {

std::string default_python() {
  const char* env_python = std::getenv("DIA_PYTHON");
  return env_python && *env_python ? env_python : DIA_PYTHON;
}

PythonTool::PythonTool(std::string command, const char* script_text, const std::string& script_name)
    : command_(std::move(command)) {
  std::string t = (std::filesystem::temp_directory_path() / ("dia-" + command_ + "-XXXXXX")).string();
  if (!mkdtemp(t.data())) throw std::runtime_error(command_ + ": cannot create a temporary directory");
  dir_ = t;
  script_ = dir_ / script_name;
  std::ofstream s(script_);
  s << script_text;
  if (!s) {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
    throw std::runtime_error(command_ + ": cannot write " + script_.string());
  }
}

PythonTool::~PythonTool() {
  std::error_code ec;
  std::filesystem::remove_all(dir_, ec);
}

void PythonTool::run(const std::string& python, const std::vector<std::string>& args) const {
  std::vector<std::string> argv = {python, script_.string()};
  argv.insert(argv.end(), args.begin(), args.end());
  std::vector<char*> p;
  for (const auto& a : argv) p.push_back(const_cast<char*>(a.c_str()));
  p.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, p[0], nullptr, nullptr, p.data(), environ);
  if (rc != 0) throw std::runtime_error(command_ + ": cannot run " + python + ": " + std::strerror(rc));
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) throw std::runtime_error(command_ + ": waitpid: " + std::strerror(errno));
  }
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128;
  if (code != 0)
    throw std::runtime_error(command_ + ": the reader failed (exit " + std::to_string(code) + "); nothing written");
}

}  // namespace dia::cli
