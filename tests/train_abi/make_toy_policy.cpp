// A small random-weight diffusion policy for the training-ABI tests and examples:
//   make_toy_policy OUT.dia [--obs-dim D] [--action-dim A] [--obs-range LO HI]
//                           [--action-range LO HI] [--seed N]
// Residual [32]^3 Mish actor, time_dim 8, K 10, K_ft 5, horizon 4, act_steps 4 (the shapes
// of tests/train_abi/toy_avoid.yaml and examples/train_*); Avoid's obs 4 / action 2 by
// default. Random weights are enough for the ABI tests (parity, bad input): they test the
// plumbing, not learning.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"

namespace {

// --help: on stdout, exit 0; a usage error: on stderr, exit 2.
int usage(std::FILE* to = stderr, int status = 2) {
  std::fprintf(to,
               "usage: make_toy_policy OUT.dia [--obs-dim D] [--action-dim A] [--obs-range LO HI] "
               "[--action-range LO HI] [--seed N]\n");
  return status;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--help" || std::string(argv[i]) == "-h") return usage(stdout, 0);
  if (argc < 2) return usage();
  // An option in OUT's place (a forgotten path) is a usage error, not a file name: it wrote
  // a checkpoint named "--help".
  if (argv[1][0] == '-') {
    std::fprintf(stderr, "make_toy_policy: the first argument is the output file, not the option %s\n", argv[1]);
    return usage();
  }
  dia::checkpoint::RandomModelSpec s;
  s.obs_dim = 4;
  s.action_dim = 2;
  s.horizon_steps = 4;
  s.act_steps = 4;
  s.denoising_steps = 10;
  s.ft_denoising_steps = 5;
  s.mlp_dims = {32, 32, 32};
  s.time_dim = 8;
  s.activation = dia::Activation::kMish;
  s.task_name = "toy";
  uint64_t seed = 1;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "make_toy_policy: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--obs-dim")
      s.obs_dim = std::atoi(next());
    else if (a == "--action-dim")
      s.action_dim = std::atoi(next());
    else if (a == "--seed")
      seed = std::strtoull(next(), nullptr, 10);
    else if (a == "--obs-range") {
      s.obs_min = std::strtof(next(), nullptr);
      s.obs_max = std::strtof(next(), nullptr);
    } else if (a == "--action-range") {
      s.action_min = std::strtof(next(), nullptr);
      s.action_max = std::strtof(next(), nullptr);
    } else {
      std::fprintf(stderr, "make_toy_policy: unknown argument %s\n", a.c_str());
      return usage();
    }
  }
  try {
    dia::checkpoint::write_file_atomic(argv[1], dia::checkpoint::make_random_model(s, seed));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_toy_policy: %s\n", e.what());
    return 1;
  }
  return 0;
}
