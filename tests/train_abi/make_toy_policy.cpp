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

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(
        stderr,
        "usage: make_toy_policy OUT.dia [--obs-dim D] [--action-dim A] [--obs-range LO HI] "
        "[--action-range LO HI] [--seed N]\n");
    return 2;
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
      return 2;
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
