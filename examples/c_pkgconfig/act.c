/* Loads a .dia checkpoint through the installed libdia and prints one deterministic and
 * one exploring action chunk (seed 1), in raw units, as "mode: a0 a1 ...".
 *   dia_act_c POLICY.dia */
#include <dia.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

static int check(dia_status st, const char* what) {
  if (st == DIA_OK) return 1;
  fprintf(stderr, "%s: %s: %s\n", what, dia_status_string(st), dia_last_error_message());
  return 0;
}

static int act_and_print(const dia_policy* policy, int deterministic, const float* obs,
                         size_t obs_len, float* chunk, size_t chunk_len) {
  dia_session_params params = dia_session_default_params();
  dia_session* session = NULL;
  size_t i;
  int good;
  params.seed = 1;
  params.deterministic = deterministic;
  if (!check(dia_session_create(policy, &params, &session), "dia_session_create")) return 0;
  good = check(dia_policy_act(session, obs, obs_len, chunk, chunk_len), "dia_policy_act");
  dia_session_free(session);
  if (!good) return 0;
  printf("%s:", deterministic ? "deterministic" : "exploring");
  for (i = 0; i < chunk_len; ++i) {
    if (!isfinite(chunk[i])) {
      fprintf(stderr, "non-finite action\n");
      return 0;
    }
    printf(" %.9g", (double)chunk[i]);
  }
  printf("\n");
  return 1;
}

int main(int argc, char** argv) {
  dia_policy* policy = NULL;
  dia_policy_info info;
  float *obs, *chunk;
  size_t obs_len, chunk_len, i;
  int good;
  if (argc != 2) {
    fprintf(stderr, "usage: %s POLICY.dia\n", argv[0]);
    return 2;
  }
  /* The header this program was compiled with must match the library's major version. */
  if ((dia_version() >> 16) != DIA_VERSION_MAJOR) {
    fprintf(stderr, "libdia %s is not ABI compatible with dia.h %d.%d.%d\n", dia_version_string(),
            DIA_VERSION_MAJOR, DIA_VERSION_MINOR, DIA_VERSION_PATCH);
    return 1;
  }
  if (!check(dia_policy_load_file(argv[1], &policy), "dia_policy_load_file")) return 1;
  info.struct_size = sizeof info;
  if (!check(dia_policy_get_info(policy, &info), "dia_policy_get_info")) {
    dia_policy_free(policy);
    return 1;
  }
  printf("libdia %s, policy '%s': obs %d x %d, actions %d x %d, K %d\n", dia_version_string(),
         info.task_name, info.cond_steps, info.obs_dim, info.horizon_steps, info.action_dim,
         info.denoising_steps);
  obs_len = (size_t)info.cond_steps * (size_t)info.obs_dim;
  chunk_len = (size_t)info.horizon_steps * (size_t)info.action_dim;
  obs = malloc(obs_len * sizeof *obs);
  chunk = malloc(chunk_len * sizeof *chunk);
  if (!obs || !chunk) {
    fprintf(stderr, "out of memory\n");
    free(obs);
    free(chunk);
    dia_policy_free(policy);
    return 1;
  }
  /* Any observation in raw units; this one is a fixed ramp so runs can be compared. */
  for (i = 0; i < obs_len; ++i) obs[i] = 0.1f * (float)(i % 7) - 0.3f;
  good = act_and_print(policy, 1, obs, obs_len, chunk, chunk_len) &&
         act_and_print(policy, 0, obs, obs_len, chunk, chunk_len);
  free(obs);
  free(chunk);
  dia_policy_free(policy);
  return good ? 0 : 1;
}
