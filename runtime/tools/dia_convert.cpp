// dia_convert --weights bf16|fp32 IN.dia OUT.dia
//
// Rewrites a checkpoint's actor weights (both actors' mlp and cond_mlp Linear layers) as
// bf16 (schema version 3, Linear.weight_bf16: each weight rounded to the nearest bf16, ties
// to even) or back to float32 (exact widening of a bf16 file; a float32 file is copied
// unchanged in content). Everything else (biases, LayerNorms, the time embedding,
// normalisation, DDPM constants, critics, metadata) is kept as it is. docs/RUNTIME.md
// "bf16 weights" says what a session does with the result.
//
// It lives beside the runtime so that a controller build (-DDIA_BUILD_TRAINER=OFF) has it;
// the trainer's `dia convert` is the same conversion (checkpoint::convert_file). IN is read and fully validated first
// (NaN, Inf or out-of-bound weights are refused with a message naming the weight); OUT is
// written atomically (a temporary file renamed over it), so a failure leaves OUT as it was.
// OUT may equal IN. Exit status 0 on success, 1 on a bad file or write failure, 2 on bad
// arguments.
#include <cstdio>
#include <cstring>
#include <string>

#include "runtime/checkpoint/checkpoint.h"

namespace {

// --help: on stdout, exit 0; a usage error: on stderr, exit 2.
int usage(std::FILE* to = stderr, int status = 2) {
  std::fprintf(to,
               "usage: dia_convert --weights bf16|fp32 IN.dia OUT.dia\n"
               "  bf16: round the actors' Linear weights to bfloat16 (nearest even); schema 3\n"
               "  fp32: widen bf16 actor weights back to float32 (exact)\n");
  return status;
}

}  // namespace

int main(int argc, char** argv) {
  std::string weights, in, out;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--weights" && i + 1 < argc) {
      weights = argv[++i];
    } else if (a == "-h" || a == "--help") {
      return usage(stdout, 0);
    } else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "dia_convert: unknown option '%s'\n", a.c_str());
      return usage();
    } else if (in.empty()) {
      in = a;
    } else if (out.empty()) {
      out = a;
    } else {
      std::fprintf(stderr, "dia_convert: unexpected argument '%s'\n", a.c_str());
      return usage();
    }
  }
  if (weights != "bf16" && weights != "fp32") {
    std::fprintf(stderr, "dia_convert: --weights must be bf16 or fp32%s%s\n",
                 weights.empty() ? "" : ", got ", weights.c_str());
    return usage();
  }
  if (in.empty() || out.empty()) return usage();

  std::string error;
  if (!dia::checkpoint::convert_file(in, out, weights, &error)) {
    std::fprintf(stderr, "dia_convert: %s\n", error.c_str());
    return 1;
  }
  std::printf("dia_convert: wrote %s (actor weights %s)\n", out.c_str(), weights.c_str());
  return 0;
}
