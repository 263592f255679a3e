// Loads a checkpoint through the C ABI (include/dia.h) and prints the actions of N act
// calls as hex floats, so the Python binding's test can compare bit for bit.
//   act_dump CKPT SEED N [--exploring] [--chain]
// Observation of call c, element i (exact in float, the same formula in the Python test):
//   obs[i] = ((7 i + 3 c) mod 11 - 5) * 0.25
// Output: one line per call, "actions h h h ...", then with --chain "chain h h h ...".
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <vector>

#include "dia.h"

static void print_row(const char* tag, const std::vector<float>& v) {
  printf("%s", tag);
  for (float x : v) printf(" %a", static_cast<double>(x));
  printf("\n");
}

static const char kUsage[] = "usage: act_dump CKPT SEED N [--exploring] [--chain]\n";

int main(int argc, char** argv) {
  // --help: usage on stdout, exit 0; a usage error: on stderr, exit 2.
  for (int i = 1; i < argc; ++i)
    if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
      fputs(kUsage, stdout);
      return 0;
    }
  if (argc < 4) {
    fputs(kUsage, stderr);
    return 2;
  }
  const char* path = argv[1];
  const unsigned long long seed = strtoull(argv[2], nullptr, 10);
  const long calls = strtol(argv[3], nullptr, 10);
  bool exploring = false, chain = false;
  for (int i = 4; i < argc; ++i) {
    if (strcmp(argv[i], "--exploring") == 0)
      exploring = true;
    else if (strcmp(argv[i], "--chain") == 0)
      chain = true;
    else
      return 2;
  }
  dia_policy* policy = nullptr;
  if (dia_policy_load_file(path, &policy) != DIA_OK) {
    fprintf(stderr, "act_dump: %s\n", dia_last_error_message());
    return 1;
  }
  dia_policy_info info;
  info.struct_size = sizeof info;
  if (dia_policy_get_info(policy, &info) != DIA_OK) {
    fprintf(stderr, "act_dump: %s\n", dia_last_error_message());
    return 1;
  }
  dia_session_params params = dia_session_default_params();
  params.seed = seed;
  params.deterministic = exploring ? 0 : 1;
  dia_session* session = nullptr;
  if (dia_session_create(policy, &params, &session) != DIA_OK) {
    fprintf(stderr, "act_dump: %s\n", dia_last_error_message());
    return 1;
  }
  const size_t obs_len = static_cast<size_t>(info.cond_steps) * static_cast<size_t>(info.obs_dim);
  const size_t act_len =
      static_cast<size_t>(info.horizon_steps) * static_cast<size_t>(info.action_dim);
  const size_t chain_len = static_cast<size_t>(info.ft_denoising_steps + 1) * act_len;
  std::vector<float> obs(obs_len), actions(act_len), latents(chain_len);
  for (long c = 0; c < calls; ++c) {
    for (size_t i = 0; i < obs_len; ++i)
      obs[i] =
          static_cast<float>(static_cast<long>((7 * i + 3 * static_cast<size_t>(c)) % 11) - 5) *
          0.25f;
    const dia_status s =
        chain ? dia_policy_act_chain(session, obs.data(), obs_len, actions.data(), act_len,
                                     latents.data(), chain_len)
              : dia_policy_act(session, obs.data(), obs_len, actions.data(), act_len);
    if (s != DIA_OK) {
      fprintf(stderr, "act_dump: %s\n", dia_last_error_message());
      return 1;
    }
    print_row("actions", actions);
    if (chain) print_row("chain", latents);
  }
  dia_session_free(session);
  dia_policy_free(policy);
  return 0;
}
