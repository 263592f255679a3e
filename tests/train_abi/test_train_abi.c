/* The training C ABI's contract (include/dia_train.h), compiled as C99 against
 * libdia_train.so + libdia.so, on the toy point environment of toy_env.h:
 *   - creation errors name their cause (NULL, n_envs, an unknown key, a missing file);
 *   - bad input (wrong lengths, NaN/Inf obs and rewards, steps outside [1, act_steps])
 *     and calls out of order are refused with their status and a message, and leave the
 *     trainer exactly as it was: a run with such calls interleaved at every decision gives
 *     metric rows and a final policy bit-identical to a clean run;
 *   - a non-finite update leaves the trainer failed (every later call refuses);
 *   - snapshot/save give usable policies; a run directory is written, locked, and resumed
 *     bit-identically.
 *   test_train_abi TOY_POLICY.dia SCRATCH_DIR */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dia.h"
#include "dia_train.h"
#include "toy_env.h"

static int g_failures = 0;
#define EXPECT(cond, ...)                                             \
  do {                                                                \
    if (!(cond)) {                                                    \
      ++g_failures;                                                   \
      fprintf(stderr, "FAIL %s:%d: %s: ", __FILE__, __LINE__, #cond); \
      fprintf(stderr, __VA_ARGS__);                                   \
      fprintf(stderr, "\n");                                          \
    }                                                                 \
  } while (0)
/* A call that must return `want` with a non-empty message. */
#define EXPECT_STATUS(call, want)                                                              \
  do {                                                                                         \
    dia_status got_ = (call);                                                                  \
    EXPECT(got_ == (want), "%s returned %s, expected %s (%s)", #call, dia_status_string(got_), \
           dia_status_string(want), dia_trainer_last_error_message());                         \
    if ((want) != DIA_OK) EXPECT(dia_trainer_last_error_message()[0] != 0, "no message");      \
  } while (0)

enum { N = 3, NSTEPS = 6, NITR = 3, O = 4, TA = 4, DA = 2, ACT = 4, MAXSTEPS = 10 };

static const char* kConfig =
    "method: dia\nseed: 7\nname: toy\nenv_name: toy_point\n"
    "denoising_steps: 10\nft_denoising_steps: 5\nhorizon_steps: 4\nact_steps: 4\n"
    "env: {n_envs: 99, reset_at_iteration: false, best_reward_threshold_for_success: -0.2}\n"
    "train:\n  n_train_itr: 3\n  n_steps: 6\n  n_threads: 1\n  save_model_freq: 1\n  val_freq: 0\n"
    "  batch_size: 45\n  update_epochs: 2\n  actor_lr: 1e-4\n  n_critic_warmup_itr: 1\n"
    "  actor_lr_scheduler: {first_cycle_steps: 10, warmup_steps: 1, min_lr: 1e-5}\n"
    "  critic_lr_scheduler: {first_cycle_steps: 10, warmup_steps: 1, min_lr: 1e-3}\n"
    "model:\n  critic: {mlp_dims: [16, 16, 16]}\n"
    "dia: {q_minibatch_size: 9, q_update_epochs: 2, v_inner_update_epochs: 2, v_inner_minibatch_size: 9,"
    " critic_q: {mlp_dims: [16, 16, 16]}, critic_v_inner: {mlp_dims: [16, 16, 16], time_dim: 8}}\n";

static const char* g_policy;

static dia_trainer* make(const char* yaml, const char* run_dir) {
  dia_trainer_params p = dia_trainer_default_params();
  p.run_dir = run_dir;
  dia_trainer* t = NULL;
  dia_status st = dia_trainer_create(yaml, g_policy, NULL, N, &p, &t);
  EXPECT(st == DIA_OK, "create: %s: %s", dia_status_string(st), dia_trainer_last_error_message());
  return t;
}

static int expects(const dia_trainer* t) {
  dia_trainer_info info;
  info.struct_size = sizeof info;
  if (dia_trainer_get_info(t, &info) != DIA_OK) return -1;
  return info.expects;
}

/* The deterministic part of a metrics row (everything before the wall times). */
static int same_row(const dia_trainer_metrics* a, const dia_trainer_metrics* b) {
  const size_t from = offsetof(dia_trainer_metrics, itr),
               to = offsetof(dia_trainer_metrics, t_rollout);
  return memcmp((const char*)a + from, (const char*)b + from, to - from) == 0;
}

/* Bad calls tried before each good one when `messy`: each must be refused and change nothing. */
static void bad_act_calls(dia_trainer* t, const float* obs, float* actions) {
  float bad[N * O];
  double r[N] = {0, 0, 0};
  uint8_t z[N] = {0, 0, 0};
  EXPECT_STATUS(dia_trainer_act(t, obs, N * O - 1, actions, N * TA * DA), DIA_ERR_SIZE_MISMATCH);
  EXPECT_STATUS(dia_trainer_act(t, obs, N * O, actions, N * TA * DA + 2), DIA_ERR_SIZE_MISMATCH);
  EXPECT_STATUS(dia_trainer_act(t, NULL, N * O, actions, N * TA * DA), DIA_ERR_NULL_ARGUMENT);
  memcpy(bad, obs, sizeof bad);
  bad[N * O - 2] = NAN;
  EXPECT_STATUS(dia_trainer_act(t, bad, N * O, actions, N * TA * DA), DIA_ERR_NON_FINITE);
  EXPECT(strstr(dia_trainer_last_error_message(), "env 2") != NULL,
         "message does not name env 2: %s", dia_trainer_last_error_message());
  bad[N * O - 2] = INFINITY;
  EXPECT_STATUS(dia_trainer_act(t, bad, N * O, actions, N * TA * DA), DIA_ERR_NON_FINITE);
  EXPECT_STATUS(dia_trainer_observe(t, N, r, z, z, obs, N * O, NULL), DIA_ERR_CALL_ORDER);
  EXPECT_STATUS(dia_trainer_update(t, NULL), DIA_ERR_CALL_ORDER);
  EXPECT(expects(t) == DIA_TRAINER_EXPECTS_ACT, "expects %d after refused calls", expects(t));
}

static void bad_observe_calls(dia_trainer* t, const float* obs, float* actions,
                              const double* rewards, const uint8_t* term, const uint8_t* trunc,
                              const float* next_obs, const dia_trainer_observe_extras* ex) {
  double r[N];
  float o[N * O];
  int32_t steps[N] = {4, 0, 4};
  dia_trainer_observe_extras bad_ex = *ex;
  EXPECT_STATUS(dia_trainer_act(t, obs, N * O, actions, N * TA * DA), DIA_ERR_CALL_ORDER);
  EXPECT_STATUS(dia_trainer_update(t, NULL), DIA_ERR_CALL_ORDER);
  EXPECT_STATUS(dia_trainer_observe(t, N + 1, rewards, term, trunc, next_obs, N * O, ex),
                DIA_ERR_SIZE_MISMATCH);
  EXPECT_STATUS(dia_trainer_observe(t, N, rewards, term, trunc, next_obs, N * O + 4, ex),
                DIA_ERR_SIZE_MISMATCH);
  memcpy(r, rewards, sizeof r);
  r[1] = NAN;
  EXPECT_STATUS(dia_trainer_observe(t, N, r, term, trunc, next_obs, N * O, ex), DIA_ERR_NON_FINITE);
  r[1] = 1e39; /* finite as a double, Inf as the float the trainer stores */
  EXPECT_STATUS(dia_trainer_observe(t, N, r, term, trunc, next_obs, N * O, ex), DIA_ERR_NON_FINITE);
  memcpy(o, next_obs, sizeof o);
  o[0] = NAN;
  EXPECT_STATUS(dia_trainer_observe(t, N, rewards, term, trunc, o, N * O, ex), DIA_ERR_NON_FINITE);
  bad_ex.final_obs = o;
  EXPECT_STATUS(dia_trainer_observe(t, N, rewards, term, trunc, next_obs, N * O, &bad_ex),
                DIA_ERR_NON_FINITE);
  bad_ex = *ex;
  bad_ex.steps_executed = steps;
  EXPECT_STATUS(dia_trainer_observe(t, N, rewards, term, trunc, next_obs, N * O, &bad_ex),
                DIA_ERR_INVALID_ARGUMENT);
  bad_ex = *ex;
  bad_ex.struct_size = 4;
  EXPECT_STATUS(dia_trainer_observe(t, N, rewards, term, trunc, next_obs, N * O, &bad_ex),
                DIA_ERR_SIZE_MISMATCH);
  EXPECT(expects(t) == DIA_TRAINER_EXPECTS_OBSERVE, "expects %d after refused calls", expects(t));
}

/* Runs iterations [from, to) of trainer t on env e; rows[i] gets iteration i's metrics. */
static void drive(dia_trainer* t, toy_env* e, float* obs, int from, int to, int messy,
                  dia_trainer_metrics* rows) {
  float actions[N * TA * DA], next_obs[N * O], final_obs[N * O];
  double rewards[N];
  uint8_t term[N], trunc[N];
  int32_t steps[N];
  dia_trainer_observe_extras ex;
  memset(&ex, 0, sizeof ex);
  ex.struct_size = sizeof ex;
  ex.final_obs = final_obs;
  ex.final_obs_len = N * O;
  ex.steps_executed = steps;
  for (int itr = from; itr < to; ++itr) {
    for (int s = 0; s < NSTEPS; ++s) {
      if (messy) bad_act_calls(t, obs, actions);
      EXPECT_STATUS(dia_trainer_act(t, obs, N * O, actions, N * TA * DA), DIA_OK);
      toy_step(e, actions, TA, ACT, rewards, term, trunc, next_obs, final_obs, steps);
      if (messy) bad_observe_calls(t, obs, actions, rewards, term, trunc, next_obs, &ex);
      EXPECT_STATUS(dia_trainer_observe(t, N, rewards, term, trunc, next_obs, N * O, &ex), DIA_OK);
      memcpy(obs, next_obs, sizeof next_obs);
    }
    if (messy)
      EXPECT_STATUS(dia_trainer_act(t, obs, N * O, actions, N * TA * DA), DIA_ERR_CALL_ORDER);
    memset(&rows[itr], 0, sizeof rows[itr]);
    rows[itr].struct_size = sizeof rows[itr];
    EXPECT_STATUS(dia_trainer_update(t, &rows[itr]), DIA_OK);
    EXPECT(rows[itr].itr == itr, "row itr %d, expected %d", rows[itr].itr, itr);
  }
}

static size_t policy_bytes(const dia_policy* p, unsigned char** out) {
  size_t n = 0;
  dia_policy_serialize(p, NULL, 0, &n);
  *out = (unsigned char*)malloc(n);
  EXPECT(dia_policy_serialize(p, *out, n, &n) == DIA_OK, "serialize: %s", dia_last_error_message());
  return n;
}

static void test_create_errors(void) {
  dia_trainer* t = NULL;
  char yaml[4096];
  EXPECT_STATUS(dia_trainer_create(kConfig, g_policy, NULL, N, NULL, NULL), DIA_ERR_NULL_ARGUMENT);
  EXPECT_STATUS(dia_trainer_create(NULL, g_policy, NULL, N, NULL, &t), DIA_ERR_NULL_ARGUMENT);
  EXPECT_STATUS(dia_trainer_create(kConfig, g_policy, NULL, 0, NULL, &t), DIA_ERR_INVALID_ARGUMENT);
  EXPECT_STATUS(dia_trainer_create(kConfig, "/nonexistent/base.dia", NULL, N, NULL, &t),
                DIA_ERR_IO);
  snprintf(yaml, sizeof yaml, "%strain_typo_key: 1\n", kConfig);
  EXPECT_STATUS(dia_trainer_create(yaml, g_policy, NULL, N, NULL, &t), DIA_ERR_INVALID_ARGUMENT);
  EXPECT(strstr(dia_trainer_last_error_message(), "train_typo_key") != NULL,
         "message does not name the key: %s", dia_trainer_last_error_message());
  snprintf(yaml, sizeof yaml, "%sdenoising_steps: 12\n", kConfig);
  EXPECT_STATUS(dia_trainer_create(yaml, g_policy, NULL, N, NULL, &t), DIA_ERR_INVALID_ARGUMENT);
  EXPECT(t == NULL, "a failed create returned a trainer");
}

int main(int argc, char** argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: test_train_abi TOY_POLICY.dia SCRATCH_DIR\n");
    return 2;
  }
  g_policy = argv[1];
  char run_dir[1024], path[1100];
  snprintf(run_dir, sizeof run_dir, "%s/run", argv[2]);

  test_create_errors();

  /* A clean run and a messy one from the same start: identical rows and final policies. */
  dia_trainer_metrics clean[NITR], messy[NITR];
  float obs[N * O];
  toy_env e;
  dia_trainer* a = make(kConfig, NULL);
  dia_trainer* b = make(kConfig, NULL);
  if (!a || !b) return 1;
  toy_init(&e, N, MAXSTEPS, obs);
  drive(a, &e, obs, 0, NITR, 0, clean);
  toy_init(&e, N, MAXSTEPS, obs);
  drive(b, &e, obs, 0, NITR, 1, messy);
  for (int i = 0; i < NITR; ++i)
    EXPECT(same_row(&clean[i], &messy[i]), "iteration %d differs after refused calls", i);
  /* 10-step episodes end after 2 full chunks and a 2-step one: 10 env steps per 3 decisions. */
  EXPECT(clean[0].env_steps == N * (4 + 4 + 2 + 4 + 4 + 2), "env_steps %lld",
         (long long)clean[0].env_steps);
  EXPECT(clean[0].train_episodes > 0 && isfinite(clean[0].train_return),
         "no finished episode counted");
  EXPECT(isfinite(clean[1].pg_loss) && isfinite(clean[1].q_loss) && isfinite(clean[1].vk_loss),
         "losses not finite");
  EXPECT(isnan(clean[0].eval_return), "the ABI evaluated (eval_return %g)", clean[0].eval_return);
  EXPECT(expects(a) == DIA_TRAINER_DONE, "expects %d after the last iteration", expects(a));
  EXPECT_STATUS(dia_trainer_act(a, obs, N * O, (float[N * TA * DA]){0}, N * TA * DA),
                DIA_ERR_CALL_ORDER);

  /* Snapshots: ordinary dia_policy objects, identical for the two runs, that act. */
  dia_policy *pa = NULL, *pb = NULL;
  EXPECT_STATUS(dia_trainer_snapshot(a, &pa), DIA_OK);
  EXPECT_STATUS(dia_trainer_snapshot(b, &pb), DIA_OK);
  if (pa && pb) {
    unsigned char *ba, *bb;
    const size_t na = policy_bytes(pa, &ba), nb = policy_bytes(pb, &bb);
    EXPECT(na == nb && memcmp(ba, bb, na) == 0, "final policies differ after refused calls");
    free(ba);
    free(bb);
    dia_session_params sp = dia_session_default_params();
    dia_session* s = NULL;
    float act[TA * DA];
    EXPECT(dia_session_create(pa, &sp, &s) == DIA_OK, "session: %s", dia_last_error_message());
    EXPECT(dia_policy_act(s, obs, O, act, TA * DA) == DIA_OK, "act: %s", dia_last_error_message());
    dia_session_free(s);
  }
  dia_trainer_free(b);
  dia_policy_free(pb);
  snprintf(path, sizeof path, "%s/saved.dia", argv[2]);
  EXPECT_STATUS(dia_trainer_save(a, path), DIA_OK);
  dia_policy* loaded = NULL;
  EXPECT(dia_policy_load_file(path, &loaded) == DIA_OK, "load saved: %s", dia_last_error_message());
  dia_policy_free(loaded);
  dia_policy_free(pa);
  dia_trainer_free(a);

  /* A run directory: written and locked; resumed after 2 iterations it continues exactly. */
  {
    dia_trainer_metrics rows[NITR];
    /* A config that does not fit the checkpoint leaves the directory usable. */
    char bad_yaml[4096];
    dia_trainer* bad = NULL;
    dia_trainer_params bp = dia_trainer_default_params();
    bp.run_dir = run_dir;
    snprintf(bad_yaml, sizeof bad_yaml, "%s", kConfig);
    strstr(bad_yaml, "horizon_steps: 4")[15] = '8'; /* parses, but the checkpoint's Ta is 4 */
    EXPECT_STATUS(dia_trainer_create(bad_yaml, g_policy, NULL, N, &bp, &bad),
                  DIA_ERR_INVALID_ARGUMENT);
    dia_trainer* r = make(kConfig, run_dir);
    if (!r) return 1;
    dia_trainer* other = NULL;
    dia_trainer_params p = dia_trainer_default_params();
    p.run_dir = run_dir;
    EXPECT_STATUS(dia_trainer_create(kConfig, g_policy, NULL, N, &p, &other),
                  DIA_ERR_INVALID_ARGUMENT);
    toy_init(&e, N, MAXSTEPS, obs);
    drive(r, &e, obs, 0, 2, 0, rows);
    dia_trainer_free(r);
    r = NULL;
    EXPECT_STATUS(dia_trainer_resume(run_dir, &r), DIA_OK);
    if (r) {
      dia_trainer_info info;
      info.struct_size = sizeof info;
      dia_trainer_get_info(r, &info);
      EXPECT(info.iteration == 2 && info.n_envs == N && info.n_steps == NSTEPS, "resumed at %d",
             info.iteration);
      drive(r, &e, obs, 2, 3, 0, rows); /* the caller's env continues (reset_at_iteration false) */
      for (int i = 0; i < NITR; ++i)
        EXPECT(same_row(&clean[i], &rows[i]), "resumed run: iteration %d differs", i);
      dia_trainer_free(r);
    }
    snprintf(path, sizeof path, "%s/metrics.csv", run_dir);
    FILE* f = fopen(path, "r");
    int lines = 0;
    for (int c; f && (c = fgetc(f)) != EOF;) lines += c == '\n';
    if (f) fclose(f);
    EXPECT(lines == 1 + NITR, "metrics.csv has %d lines", lines);
  }

  /* A non-finite update: the trainer is failed, and says so to every later call. */
  {
    /* kConfig with train.reward_scale_running: false (raw rewards reach the GAE). */
    char yaml2[4200];
    const char* k = "  n_threads: 1\n";
    const char* after = strstr(kConfig, k) + strlen(k);
    snprintf(yaml2, sizeof yaml2, "%.*s  reward_scale_running: false\n%s", (int)(after - kConfig),
             kConfig, after);
    dia_trainer* t = make(yaml2, NULL);
    if (!t) return 1;
    float actions[N * TA * DA], next_obs[N * O], final_obs[N * O];
    double rewards[N];
    uint8_t term[N], trunc[N];
    int32_t steps[N];
    toy_init(&e, N, MAXSTEPS, obs);
    for (int s = 0; s < NSTEPS; ++s) {
      EXPECT_STATUS(dia_trainer_act(t, obs, N * O, actions, N * TA * DA), DIA_OK);
      toy_step(&e, actions, TA, ACT, rewards, term, trunc, next_obs, final_obs, steps);
      for (int i = 0; i < N; ++i) rewards[i] = 3e38; /* float-finite; its GAE sums overflow */
      EXPECT_STATUS(dia_trainer_observe(t, N, rewards, term, trunc, next_obs, N * O, NULL), DIA_OK);
      memcpy(obs, next_obs, sizeof next_obs);
    }
    EXPECT_STATUS(dia_trainer_update(t, NULL), DIA_ERR_NON_FINITE);
    dia_trainer_info info;
    info.struct_size = sizeof info;
    EXPECT_STATUS(dia_trainer_get_info(t, &info), DIA_OK);
    EXPECT(info.failed == 1, "not marked failed");
    EXPECT_STATUS(dia_trainer_update(t, NULL), DIA_ERR_TRAINER_FAILED);
    EXPECT_STATUS(dia_trainer_act(t, obs, N * O, actions, N * TA * DA), DIA_ERR_TRAINER_FAILED);
    dia_policy* p = NULL;
    EXPECT_STATUS(dia_trainer_snapshot(t, &p), DIA_ERR_TRAINER_FAILED);
    EXPECT_STATUS(dia_trainer_save(t, path), DIA_ERR_TRAINER_FAILED);
    dia_trainer_free(t);
  }

  if (g_failures) {
    fprintf(stderr, "test_train_abi: %d failure(s)\n", g_failures);
    return 1;
  }
  printf("test_train_abi: all checks passed\n");
  return 0;
}
