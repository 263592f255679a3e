/* include/dia.h used from strict C99 (-std=c99 -pedantic -Werror), linked to libdia.so:
 * load a checkpoint file, query it, act in every variant, check statuses and shapes.
 * Usage: dia_test_c_api CHECKPOINT.dia */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dia.h"

static int failures = 0;

#define CHECK(cond)                                                              \
  do {                                                                           \
    if (!(cond)) {                                                               \
      fprintf(stderr, "%s:%d: CHECK failed: %s (last error: %s)\n", __FILE__,    \
              __LINE__, #cond, dia_last_error_message());                        \
      ++failures;                                                                \
    }                                                                            \
  } while (0)

int main(int argc, char** argv) {
  dia_policy* policy = NULL;
  dia_session* session = NULL;
  dia_policy_info info;
  dia_session_params params;
  size_t obs_len, act_len, chain_len, i;
  float *obs, *actions, *chain, *batch_actions;
  dia_status st;

  if (argc != 2) {
    fprintf(stderr, "usage: %s CHECKPOINT.dia\n", argv[0]);
    return 2;
  }
  CHECK(dia_version() == (uint32_t)DIA_VERSION);
  CHECK(strlen(dia_version_string()) > 0);

  st = dia_policy_load_file("/definitely/not/here.dia", &policy);
  CHECK(st == DIA_ERR_IO);
  CHECK(policy == NULL);
  CHECK(strlen(dia_last_error_message()) > 0);

  st = dia_policy_load_file(argv[1], &policy);
  CHECK(st == DIA_OK);
  if (st != DIA_OK) return 1;

  memset(&info, 0, sizeof info);
  info.struct_size = sizeof info;
  CHECK(dia_policy_get_info(policy, &info) == DIA_OK);
  CHECK(info.obs_dim == 4 && info.action_dim == 2 && info.horizon_steps == 4);
  CHECK(info.denoising_steps == 20 && info.ft_denoising_steps == 10);
  CHECK(info.task_name != NULL && strcmp(info.task_name, "avoid-random-test") == 0);

  params = dia_session_default_params();
  CHECK(params.struct_size == sizeof params && params.max_batch == 1 && params.deterministic == 1);
  params.max_batch = 3;
  params.seed = 5;
  CHECK(dia_session_create(policy, &params, &session) == DIA_OK);
  if (!session) return 1;

  obs_len = (size_t)(info.cond_steps * info.obs_dim);
  act_len = (size_t)(info.horizon_steps * info.action_dim);
  chain_len = (size_t)(info.ft_denoising_steps + 1) * act_len;
  obs = (float*)calloc(3 * obs_len, sizeof(float));
  actions = (float*)calloc(3 * act_len, sizeof(float));
  chain = (float*)calloc(3 * chain_len, sizeof(float));
  batch_actions = (float*)calloc(3 * act_len, sizeof(float));
  if (!obs || !actions || !chain || !batch_actions) return 1;
  for (i = 0; i < 3 * obs_len; ++i) obs[i] = 0.1f * (float)i - 0.5f;

  CHECK(dia_policy_act(session, obs, obs_len, actions, act_len) == DIA_OK);
  CHECK(dia_policy_act_chain(session, obs + obs_len, obs_len, actions + act_len, act_len, chain,
                             chain_len) == DIA_OK);
  CHECK(dia_policy_act(session, obs + 2 * obs_len, obs_len, actions + 2 * act_len, act_len) == DIA_OK);
  for (i = 0; i < 3 * act_len; ++i) CHECK(isfinite(actions[i]));
  /* Deterministic mode, no final clip, [-1, 1] action ranges: the chain's last entry is
   * the returned action. */
  for (i = 0; i < act_len; ++i) CHECK(fabsf(chain[10 * act_len + i] - actions[act_len + i]) < 1e-6f);

  /* A batch of 3 after a reseed reproduces the three sequential calls exactly. */
  CHECK(dia_session_reseed(session, 5) == DIA_OK);
  CHECK(dia_policy_act_batch(session, 3, obs, 3 * obs_len, batch_actions, 3 * act_len, NULL, 0) == DIA_OK);
  CHECK(memcmp(actions, batch_actions, 3 * act_len * sizeof(float)) == 0);

  /* The same batch split over two threads (since 0.3): the same bits. */
  {
    dia_session* split = NULL;
    dia_session_params sp = dia_session_default_params();
    CHECK(sp.threads == 1);
    sp.seed = 5;
    sp.max_batch = 3;
    sp.threads = 2;
    CHECK(dia_session_create(policy, &sp, &split) == DIA_OK);
    if (split) {
      memset(batch_actions, 0, 3 * act_len * sizeof(float));
      CHECK(dia_policy_act_batch(split, 3, obs, 3 * obs_len, batch_actions, 3 * act_len, NULL, 0) == DIA_OK);
      CHECK(memcmp(actions, batch_actions, 3 * act_len * sizeof(float)) == 0);
      dia_session_free(split);
    }
    sp.threads = -1;
    split = NULL;
    CHECK(dia_session_create(policy, &sp, &split) == DIA_ERR_INVALID_ARGUMENT);
    CHECK(split == NULL);
  }

  /* Bad input: statuses and messages, never a crash. */
  CHECK(dia_policy_act(session, NULL, obs_len, actions, act_len) == DIA_ERR_NULL_ARGUMENT);
  CHECK(dia_policy_act(session, obs, obs_len + 1, actions, act_len) == DIA_ERR_SIZE_MISMATCH);
  CHECK(dia_policy_act_batch(session, 4, obs, 4 * obs_len, actions, 4 * act_len, NULL, 0) ==
        DIA_ERR_INVALID_ARGUMENT);
  obs[0] = (float)NAN;
  CHECK(dia_policy_act(session, obs, obs_len, actions, act_len) == DIA_ERR_NON_FINITE);
  CHECK(strlen(dia_last_error_message()) > 0);
  params.struct_size = 3;
  {
    dia_session* bad = NULL;
    CHECK(dia_session_create(policy, &params, &bad) == DIA_ERR_SIZE_MISMATCH);
    CHECK(bad == NULL);
  }

  printf("C99 client: %s, action[0] = %.6f, %d failure(s)\n", dia_version_string(), batch_actions[0],
         failures);
  free(obs);
  free(actions);
  free(chain);
  free(batch_actions);
  dia_session_free(session);
  dia_policy_free(policy);
  return failures == 0 ? 0 : 1;
}
