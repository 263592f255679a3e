// Loads a .dia checkpoint through the installed libdia and prints one deterministic and
// one exploring action chunk (seed 1), in raw units, as "mode: a0 a1 ...".
//   dia_act_cpp POLICY.dia
#include <dia.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

namespace {

struct PolicyDeleter {
  void operator()(dia_policy* p) const { dia_policy_free(p); }
};
struct SessionDeleter {
  void operator()(dia_session* s) const { dia_session_free(s); }
};

bool ok(dia_status st, const char* what) {
  if (st == DIA_OK) return true;
  std::fprintf(stderr, "%s: %s: %s\n", what, dia_status_string(st), dia_last_error_message());
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s POLICY.dia\n", argv[0]);
    return 2;
  }
  // The header this program was compiled with must match the library's major version.
  if ((dia_version() >> 16) != DIA_VERSION_MAJOR) {
    std::fprintf(stderr, "libdia %s is not ABI compatible with dia.h %d.%d.%d\n",
                 dia_version_string(), DIA_VERSION_MAJOR, DIA_VERSION_MINOR, DIA_VERSION_PATCH);
    return 1;
  }
  dia_policy* raw_policy = nullptr;
  if (!ok(dia_policy_load_file(argv[1], &raw_policy), "dia_policy_load_file")) return 1;
  std::unique_ptr<dia_policy, PolicyDeleter> policy(raw_policy);

  dia_policy_info info;
  info.struct_size = sizeof info;
  if (!ok(dia_policy_get_info(policy.get(), &info), "dia_policy_get_info")) return 1;
  std::printf("libdia %s, policy '%s': obs %d x %d, actions %d x %d, K %d\n", dia_version_string(),
              info.task_name, info.cond_steps, info.obs_dim, info.horizon_steps, info.action_dim,
              info.denoising_steps);

  // Any observation in raw units; this one is a fixed ramp so runs can be compared.
  std::vector<float> obs(static_cast<size_t>(info.cond_steps) * info.obs_dim);
  for (size_t i = 0; i < obs.size(); ++i) obs[i] = 0.1f * static_cast<float>(i % 7) - 0.3f;
  std::vector<float> chunk(static_cast<size_t>(info.horizon_steps) * info.action_dim);

  for (int deterministic = 1; deterministic >= 0; --deterministic) {
    dia_session_params params = dia_session_default_params();
    params.seed = 1;
    params.deterministic = deterministic;
    dia_session* raw_session = nullptr;
    if (!ok(dia_session_create(policy.get(), &params, &raw_session), "dia_session_create"))
      return 1;
    std::unique_ptr<dia_session, SessionDeleter> session(raw_session);
    if (!ok(dia_policy_act(session.get(), obs.data(), obs.size(), chunk.data(), chunk.size()),
            "dia_policy_act"))
      return 1;
    std::printf("%s:", deterministic ? "deterministic" : "exploring");
    for (float a : chunk) {
      if (!std::isfinite(a)) {
        std::fprintf(stderr, "non-finite action\n");
        return 1;
      }
      std::printf(" %.9g", static_cast<double>(a));
    }
    std::printf("\n");
  }
  return 0;
}
