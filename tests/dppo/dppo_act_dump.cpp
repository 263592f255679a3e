// Runs an imported DPPO policy for tests/dppo/test_import_dppo.py, which compares it with
// its torch reference sampler:
//   dppo_act_dump CKPT OBS_FILE N SEED
// OBS_FILE holds N raw observations (N x To*Do float32, little-endian). For each call c
// (counter c of a session with key SEED) it prints, as hex floats:
//   noise c d v...   for every draw d = 0..K (docs/RNG.md: d = 0 the initial latent, d =
//                    1 + k the z of chain step k), unclipped, as the runtime draws them;
//   det c v...       the deterministic session's last latent (normalised, before
//                    final_action_clip_value) then its raw action;
//   exp c v...       the same for the exploring session;
//   critic i out in v...  layer i of critics.value (weight row-major, then bias), if any.
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/policy.h"

namespace {

void row(const char* tag, long c, const std::vector<float>& a, const float* b, size_t nb) {
  std::printf("%s %ld", tag, c);
  for (float x : a) std::printf(" %a", static_cast<double>(x));
  for (size_t i = 0; i < nb; ++i) std::printf(" %a", static_cast<double>(b[i]));
  std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
  // --help: usage on stdout, exit 0; a usage error: on stderr, exit 2.
  constexpr const char* kUsage = "usage: dppo_act_dump CKPT OBS_FILE N SEED\n";
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--help" || std::string(argv[i]) == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    }
  if (argc != 5) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  dia::PolicyModel model;
  std::string error;
  if (!dia::checkpoint::read_file(argv[1], &model, &error)) {
    std::fprintf(stderr, "dppo_act_dump: %s\n", error.c_str());
    return 1;
  }
  auto policy = dia::Policy::create(std::move(model), &error);
  if (!policy) {
    std::fprintf(stderr, "dppo_act_dump: %s\n", error.c_str());
    return 1;
  }
  const long n = std::strtol(argv[3], nullptr, 10);
  const uint64_t seed = std::strtoull(argv[4], nullptr, 10);
  const size_t O = static_cast<size_t>(policy->obs_size()),
               A = static_cast<size_t>(policy->action_size());
  const size_t C = static_cast<size_t>(policy->chain_size());
  std::vector<float> obs(static_cast<size_t>(n) * O);
  std::ifstream f(argv[2], std::ios::binary);
  if (!f.read(reinterpret_cast<char*>(obs.data()),
              static_cast<std::streamsize>(obs.size() * sizeof(float)))) {
    std::fprintf(stderr, "dppo_act_dump: cannot read %ld observations from %s\n", n, argv[2]);
    return 1;
  }
  if (policy->model().critics && policy->model().critics->value) {
    const auto& layers = policy->model().critics->value->layers;
    for (size_t i = 0; i < layers.size(); ++i) {
      std::printf("critic %zu %d %d", i, layers[i].out, layers[i].in);
      for (float x : layers[i].weight) std::printf(" %a", static_cast<double>(x));
      for (float x : layers[i].bias) std::printf(" %a", static_cast<double>(x));
      std::printf("\n");
    }
  }
  const int K = policy->denoising_steps();
  std::vector<float> z(A), act(A), chain(C), last(A);
  for (long c = 0; c < n; ++c)
    for (int d = 0; d <= K; ++d) {
      dia::runtime_noise(seed, static_cast<uint64_t>(c), static_cast<uint32_t>(d), A, z.data());
      std::printf("noise %ld %d", c, d);
      for (float x : z) std::printf(" %a", static_cast<double>(x));
      std::printf("\n");
    }
  for (int mode = 0; mode < 2; ++mode) {
    dia::SessionOptions o;
    o.seed = seed;
    o.deterministic = mode == 0;
    dia::Session s(*policy, o);
    for (long c = 0; c < n; ++c) {
      const char* msg = nullptr;
      if (s.act(obs.data() + static_cast<size_t>(c) * O, act.data(), chain.data(), &msg) !=
          dia::Status::kOk) {
        std::fprintf(stderr, "dppo_act_dump: act: %s\n", msg ? msg : "?");
        return 1;
      }
      last.assign(chain.end() - static_cast<std::ptrdiff_t>(A), chain.end());
      row(mode == 0 ? "det" : "exp", c, last, act.data(), A);
    }
  }
  return 0;
}
