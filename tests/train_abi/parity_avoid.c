/* Drives the built-in Avoid task through the training C ABI (include/dia_train.h) the way
 * `dia finetune` drives it, for the parity test (parity_cli.sh):
 *   parity_avoid CONFIG.yaml BASE.dia RUN_DIR N_ENVS [--no-reset-at-iteration]
 *   parity_avoid --resume RUN_DIR
 * The config's own env.reset_at_iteration must agree with the flag (the caller decides when
 * its environments reset; the trainer only needs to know). --resume continues a run
 * directory (one `dia finetune` wrote, say) through dia_trainer_resume with fresh envs,
 * reset at every iteration (env.reset_at_iteration true only). Compiled as C99. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dia_train.h"

static char* read_text(const char* path) {
  FILE* f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  char* s = (char*)malloc((size_t)n + 1);
  if (s && fread(s, 1, (size_t)n, f) != (size_t)n) {
    free(s);
    s = NULL;
  }
  if (s) s[n] = 0;
  fclose(f);
  return s;
}

#define CHECK(call)                                                                \
  do {                                                                             \
    dia_status st_ = (call);                                                       \
    if (st_ != DIA_OK) {                                                           \
      fprintf(stderr, "parity_avoid: %s: %s: %s\n", #call, dia_status_string(st_), \
              dia_trainer_last_error_message());                                   \
      return 1;                                                                    \
    }                                                                              \
  } while (0)

static const char kUsage[] =
    "usage: parity_avoid CONFIG.yaml BASE.dia RUN_DIR N_ENVS [--no-reset-at-iteration]\n"
    "       parity_avoid --resume RUN_DIR\n";

int main(int argc, char** argv) {
  /* --help: usage on stdout, exit 0; a usage error: on stderr, exit 2. */
  for (int i = 1; i < argc; ++i)
    if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
      fputs(kUsage, stdout);
      return 0;
    }
  const int resume = argc == 3 && strcmp(argv[1], "--resume") == 0;
  if (argc < 5 && !resume) {
    fputs(kUsage, stderr);
    return 2;
  }
  const int reset_each_iteration =
      resume || !(argc > 5 && strcmp(argv[5], "--no-reset-at-iteration") == 0);
  dia_trainer* tr = NULL;
  if (resume) {
    CHECK(dia_trainer_resume(argv[2], &tr));
  } else {
    char* yaml = read_text(argv[1]);
    if (!yaml) {
      fprintf(stderr, "parity_avoid: cannot read %s\n", argv[1]);
      return 1;
    }
    dia_trainer_params params = dia_trainer_default_params();
    params.run_dir = argv[3];
    CHECK(dia_trainer_create(yaml, argv[2], NULL, atoi(argv[4]), &params, &tr));
    free(yaml);
  }
  dia_trainer_info info;
  info.struct_size = sizeof info;
  CHECK(dia_trainer_get_info(tr, &info));
  dia_task_env* env = NULL;
  CHECK(dia_task_env_create(tr, &env));

  const size_t N = (size_t)info.n_envs, O = (size_t)info.cond_steps * info.obs_dim;
  const size_t A = (size_t)info.horizon_steps * info.action_dim;
  float* obs = (float*)malloc(N * O * sizeof(float));
  float* final_obs = (float*)malloc(N * O * sizeof(float));
  float* actions = (float*)malloc(N * A * sizeof(float));
  double* rewards = (double*)malloc(N * sizeof(double));
  uint8_t* terminated = (uint8_t*)malloc(N);
  uint8_t* truncated = (uint8_t*)malloc(N);
  int32_t* steps = (int32_t*)malloc(N * sizeof(int32_t));
  int32_t* success = (int32_t*)malloc(N * sizeof(int32_t));
  dia_trainer_observe_extras ex;
  memset(&ex, 0, sizeof ex);
  ex.struct_size = sizeof ex;
  ex.final_obs = final_obs;
  ex.final_obs_len = N * O;
  ex.steps_executed = steps;
  ex.success_step = success;

  for (int itr = info.iteration; itr < info.n_train_itr; ++itr) {
    if (itr == info.iteration || reset_each_iteration)
      CHECK(dia_task_env_reset(env, tr, obs, N * O));
    for (int t = 0; t < info.n_steps; ++t) {
      CHECK(dia_trainer_act(tr, obs, N * O, actions, N * A));
      CHECK(dia_task_env_step(env, tr, actions, N * A, rewards, terminated, truncated, obs,
                              final_obs, N * O, steps, success));
      CHECK(dia_trainer_observe(tr, N, rewards, terminated, truncated, obs, N * O, &ex));
    }
    dia_trainer_metrics m;
    memset(&m, 0, sizeof m);
    m.struct_size = sizeof m;
    CHECK(dia_trainer_update(tr, &m));
    printf("itr %d: env steps %lld, train return %.4f, episodes %d, pg loss %.4g\n", m.itr,
           (long long)m.env_steps, m.train_return, m.train_episodes, m.pg_loss);
  }
  dia_task_env_free(env);
  dia_trainer_free(tr);
  free(obs);
  free(final_obs);
  free(actions);
  free(rewards);
  free(terminated);
  free(truncated);
  free(steps);
  free(success);
  return 0;
}
