// Writes a random-weight checkpoint (make_random_model + write_file_atomic), for the
// Python tests, benches and the README's demo.
//   make_random_checkpoint OUT.dia [--preset avoid|lift|square|one-leg|tiny] [--seed N]
//                          [--critics] [--final-clip V] [--obs-range LO HI]
//                          [--action-range LO HI]
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"

namespace {

// --help: on stdout, exit 0; a usage error: on stderr, exit 2.
int usage(std::FILE* to = stderr, int status = 2) {
  std::fprintf(to,
               "usage: make_random_checkpoint OUT.dia [--preset avoid|lift|square|one-leg|tiny]"
               " [--seed N] [--critics] [--final-clip V] [--obs-range LO HI]"
               " [--action-range LO HI]\n");
  return status;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--help" || std::string(argv[i]) == "-h") return usage(stdout, 0);
  if (argc < 2) return usage();
  const std::string out = argv[1];
  // An option in OUT's place (`--help`, a forgotten path) is a usage error, not a file name.
  if (out.empty() || out[0] == '-') return usage();
  std::string preset = "avoid";
  uint64_t seed = 0;
  bool critics = false;
  float final_clip = 0.0f;
  bool has_final_clip = false;
  float obs_lo = -1.0f, obs_hi = 1.0f, act_lo = -1.0f, act_hi = 1.0f;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--preset" && i + 1 < argc) {
      preset = argv[++i];
    } else if (a == "--seed" && i + 1 < argc) {
      seed = std::strtoull(argv[++i], nullptr, 10);
    } else if (a == "--critics") {
      critics = true;
    } else if (a == "--final-clip" && i + 1 < argc) {
      final_clip = std::strtof(argv[++i], nullptr);
      has_final_clip = true;
    } else if (a == "--obs-range" && i + 2 < argc) {
      obs_lo = std::strtof(argv[++i], nullptr);
      obs_hi = std::strtof(argv[++i], nullptr);
    } else if (a == "--action-range" && i + 2 < argc) {
      act_lo = std::strtof(argv[++i], nullptr);
      act_hi = std::strtof(argv[++i], nullptr);
    } else {
      return usage();
    }
  }
  auto spec = dia::checkpoint::preset_spec(preset);
  if (!spec) {
    std::fprintf(stderr, "make_random_checkpoint: unknown preset '%s'\n", preset.c_str());
    return 2;
  }
  spec->obs_min = obs_lo, spec->obs_max = obs_hi;
  spec->action_min = act_lo, spec->action_max = act_hi;
  if (has_final_clip) spec->final_action_clip_value = final_clip;
  if (critics) {
    spec->with_value = true;
    spec->num_q_heads = 2;
    spec->with_inner_value = true;
  }
  try {
    const dia::PolicyModel m = dia::checkpoint::make_random_model(*spec, seed);
    dia::checkpoint::write_file_atomic(out, m);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_random_checkpoint: %s\n", e.what());
    return 1;
  }
  return 0;
}
