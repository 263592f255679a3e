// dia_checkpoint_diff A.dia B.dia [--ignore-config]: exit 0 when the two checkpoints hold
// the same model (every field, floats bitwise; runtime/checkpoint's models_equal), else
// print the first difference and exit 1 (2 for an unreadable file). With --ignore-config
// the metadata's config text and creator are not compared: `dia demo` writes its configs
// to a fresh temporary directory whose name the config records, and the creator names the
// dia version that wrote the file, so two demo runs of two versions differ there even when
// every weight agrees. compare_runs.py uses it to prove a refactoring changed no weights
// (issue 15).
#include <cstdio>
#include <cstring>
#include <string>

#include "runtime/checkpoint/checkpoint.h"

int main(int argc, char** argv) {
  bool ignore_config = false;
  const char* path[2] = {nullptr, nullptr};
  int n = 0;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--ignore-config") == 0)
      ignore_config = true;
    else if (n < 2)
      path[n++] = argv[i];
    else
      n = 3;
  }
  if (n != 2) {
    std::fprintf(stderr, "usage: dia_checkpoint_diff A.dia B.dia [--ignore-config]\n");
    return 2;
  }
  dia::PolicyModel m[2];
  for (int i = 0; i < 2; ++i) {
    std::string error;
    if (!dia::checkpoint::read_file(path[i], &m[i], &error)) {
      std::fprintf(stderr, "dia_checkpoint_diff: %s: %s\n", path[i], error.c_str());
      return 2;
    }
  }
  if (ignore_config) {
    m[1].metadata.config_text = m[0].metadata.config_text;
    m[1].metadata.creator = m[0].metadata.creator;
  }
  std::string where;
  if (!dia::checkpoint::models_equal(m[0], m[1], &where)) {
    std::printf("%s and %s differ: %s\n", path[0], path[1], where.c_str());
    return 1;
  }
  return 0;
}
