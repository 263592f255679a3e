/* Fine-tune a diffusion policy with DIA from C on your own environment, through
 * include/dia_train.h (libdia_train.so + libdia.so):
 *
 *   train_point CONFIG.yaml BASE.dia OUT.dia [RUN_DIR]
 *
 * The environment is a point in the plane that must reach a goal (observation x, y, goal x,
 * goal y; action a 2-d velocity); stand-in for a simulator or a robot cell. The loop is all
 * a user writes: act, execute each env's chunk with DPPO's semantics, observe, update; then
 * save the fine-tuned policy (deploy it with include/dia.h). config.yaml is the run's
 * configuration (examples/train_c/point.yaml).
 *
 * Plumbing only: at point.yaml's toy size, from a random-weight base, the printed train
 * return shows no learning against the control (actor lr 0); examples/train_c/README.md
 * says why, and examples/train_python is the example that learns. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dia.h"
#include "dia_train.h"

enum { MAX_ENVS = 64, OBS = 4, ACT_DIM = 2, MAX_STEPS = 20 };

typedef struct {
  float x, y, gx, gy;
  int elapsed, episode;
} point;

static void reset(point* p, int i) {
  p->x = 0.02f * (float)((p->episode * 3 + i) % 5) - 0.04f;
  p->y = 0.0f;
  p->gx = ((p->episode + i) % 2) ? 0.5f : -0.5f;
  p->gy = 0.5f;
  p->elapsed = 0;
  ++p->episode;
}

static void observe_into(const point* p, float* o) {
  o[0] = p->x, o[1] = p->y, o[2] = p->gx, o[3] = p->gy;
}

/* One env step; returns the reward, sets *terminated (goal reached) / *truncated. */
static double step(point* p, const float* a, int* terminated, int* truncated) {
  p->x += 0.05f * a[0];
  p->y += 0.05f * a[1];
  const double d = hypot(p->x - p->gx, p->y - p->gy);
  *terminated = d < 0.05;
  *truncated = ++p->elapsed >= MAX_STEPS;
  return *terminated ? 1.0 : -d;
}

static char* read_text(const char* path) {
  FILE* f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  const long n = ftell(f);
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

#define CHECK(call)                                                                      \
  do {                                                                                   \
    const dia_status st_ = (call);                                                       \
    if (st_ != DIA_OK) {                                                                 \
      fprintf(stderr, "train_point: %s failed: %s: %s\n", #call, dia_status_string(st_), \
              dia_trainer_last_error_message());                                         \
      return 1;                                                                          \
    }                                                                                    \
  } while (0)

static const char kUsage[] = "usage: train_point CONFIG.yaml BASE.dia OUT.dia [RUN_DIR]\n";

int main(int argc, char** argv) {
  /* --help: usage on stdout, exit 0; a usage error: on stderr, exit 2. */
  for (int i = 1; i < argc; ++i)
    if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
      fputs(kUsage, stdout);
      return 0;
    }
  if (argc < 4) {
    fputs(kUsage, stderr);
    return 2;
  }
  char* yaml = read_text(argv[1]);
  if (!yaml) {
    fprintf(stderr, "train_point: cannot read %s\n", argv[1]);
    return 1;
  }
  const int n_envs = 8;
  dia_trainer_params params = dia_trainer_default_params();
  params.run_dir = argc > 4 ? argv[4] : NULL;
  dia_trainer* trainer = NULL;
  CHECK(dia_trainer_create(yaml, argv[2], NULL, n_envs, &params, &trainer));
  free(yaml);
  dia_trainer_info info;
  info.struct_size = sizeof info;
  CHECK(dia_trainer_get_info(trainer, &info));
  if (info.obs_dim != OBS || info.action_dim != ACT_DIM || info.cond_steps != 1) {
    fprintf(stderr, "train_point: the base policy must take 4 observations and give 2-d actions\n");
    return 1;
  }
  const size_t A = (size_t)info.horizon_steps * ACT_DIM;
  point envs[MAX_ENVS];
  float obs[MAX_ENVS * OBS], final_obs[MAX_ENVS * OBS], actions[MAX_ENVS * 16 * ACT_DIM];
  double rewards[MAX_ENVS];
  uint8_t terminated[MAX_ENVS], truncated[MAX_ENVS];
  int32_t steps[MAX_ENVS];
  if (A > 16 * ACT_DIM) return 1;
  memset(envs, 0, sizeof envs);
  dia_trainer_observe_extras extras;
  memset(&extras, 0, sizeof extras);
  extras.struct_size = sizeof extras;
  extras.final_obs = final_obs;
  extras.final_obs_len = (size_t)n_envs * OBS;
  extras.steps_executed = steps;

  for (int itr = 0; itr < info.n_train_itr; ++itr) {
    for (int i = 0; i < n_envs; ++i) { /* env.reset_at_iteration: true */
      reset(&envs[i], i);
      observe_into(&envs[i], obs + i * OBS);
    }
    for (int t = 0; t < info.n_steps; ++t) {
      CHECK(dia_trainer_act(trainer, obs, (size_t)n_envs * OBS, actions, (size_t)n_envs * A));
      for (int i = 0; i < n_envs; ++i) { /* DPPO's chunk semantics */
        int term = 0, trunc = 0;
        rewards[i] = 0;
        steps[i] = 0;
        for (int k = 0; k < info.act_steps && !term && !trunc; ++k) {
          rewards[i] += step(&envs[i], actions + i * A + (size_t)k * ACT_DIM, &term, &trunc);
          ++steps[i];
        }
        terminated[i] = (uint8_t)term;
        truncated[i] = (uint8_t)trunc;
        observe_into(&envs[i], final_obs + i * OBS);
        if (term || trunc) reset(&envs[i], i); /* next_obs is the new episode's first */
        observe_into(&envs[i], obs + i * OBS);
      }
      CHECK(dia_trainer_observe(trainer, (size_t)n_envs, rewards, terminated, truncated, obs,
                                (size_t)n_envs * OBS, &extras));
    }
    dia_trainer_metrics m;
    memset(&m, 0, sizeof m);
    m.struct_size = sizeof m;
    CHECK(dia_trainer_update(trainer, &m));
    printf("itr %d: env steps %lld, episodes %d, train return %.3f, pg loss %.4f, q loss %.4f\n",
           m.itr, (long long)m.env_steps, m.train_episodes, m.train_return, m.pg_loss, m.q_loss);
  }
  CHECK(dia_trainer_save(trainer, argv[3]));

  /* Deploy: the saved policy through the inference ABI. */
  dia_policy* policy = NULL;
  dia_session* session = NULL;
  dia_session_params sp = dia_session_default_params();
  float chunk[16 * ACT_DIM];
  if (dia_policy_load_file(argv[3], &policy) != DIA_OK ||
      dia_session_create(policy, &sp, &session) != DIA_OK ||
      dia_policy_act(session, obs, OBS, chunk, A) != DIA_OK) {
    fprintf(stderr, "train_point: deploying %s: %s\n", argv[3], dia_last_error_message());
    return 1;
  }
  printf("wrote %s; its first deterministic action: (%.4f, %.4f)\n", argv[3], chunk[0], chunk[1]);
  dia_session_free(session);
  dia_policy_free(policy);
  dia_trainer_free(trainer);
  return 0;
}
