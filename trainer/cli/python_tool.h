// The embedded Python readers of `dia import-d3il` and `dia import-dppo`: their formats
// (pickled numpy arrays, torch.save files) are only readable from Python, so each command
// carries its script (scripts/import_*.py, compiled into the program) and runs it with the
// system python3 in a private temporary directory, which the script writes its output to.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace dia::cli {

// The interpreter the import commands run: $DIA_PYTHON, else the python3 found at
// configure time (DIA_PYTHON, /usr/bin/python3 on Debian).
std::string default_python();

class PythonTool {
 public:
  // Creates a fresh temporary directory and writes `script_text` into it as `script_name`.
  // `command` ("import-dppo") prefixes every error message.
  PythonTool(std::string command, const char* script_text, const std::string& script_name);
  ~PythonTool();  // removes the directory and everything the script wrote there
  PythonTool(const PythonTool&) = delete;
  PythonTool& operator=(const PythonTool&) = delete;

  // The directory the script may write its output to.
  const std::filesystem::path& dir() const { return dir_; }
  // Runs `python script args...` and waits; throws std::runtime_error when it cannot start
  // or exits with a nonzero status (its own stderr has said why).
  void run(const std::string& python, const std::vector<std::string>& args) const;

 private:
  std::string command_;
  std::filesystem::path dir_, script_;
};

}  // namespace dia::cli
