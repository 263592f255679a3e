// Test fixture tool: writes a random-weight checkpoint (Avoid dimensions, a narrow MLP so
// the C test runs fast) for the C99 test program. Usage: PROGRAM OUT.dia
#include <cstdio>
#include <exception>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT.dia\n", argv[0]);
    return 2;
  }
  try {
    dia::checkpoint::RandomModelSpec spec;
    spec.mlp_dims = {64, 64, 64};
    spec.task_name = "avoid-random-test";
    dia::checkpoint::write_file_atomic(argv[1], dia::checkpoint::make_random_model(spec, 2024));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
