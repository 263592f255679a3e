/*
 * anytime_controller: a fixed-rate control loop over the anytime act API (include/dia.h,
 * docs/RUNTIME.md "Anytime act").
 *
 *   anytime_controller POLICY.dia [--hz 500] [--seconds 2] [--steps-per-tick N] [--seed S]
 *                                 [--no-verify] [--rt-priority P]
 *
 * Every tick (absolute deadlines on CLOCK_MONOTONIC, clock_nanosleep with TIMER_ABSTIME) it
 * reads the plant's observation, emits ONE action of the current chunk to the plant, and
 * spends at most N denoising steps (dia_policy_act_step) on the NEXT chunk, which was begun
 * (dia_policy_act_begin) from the observation at the tick the current chunk started. A chunk
 * holds act_steps actions, so N defaults to ceil(K / act_steps): the next chunk is done by
 * the time the current one runs out. The plant is a toy (a clipped integrator of the
 * action); a real controller replaces plant_observe / plant_apply.
 *
 * A late tick is not dropped: its successor starts at once (catch-up), so a run always has
 * hz * seconds ticks and emits that many actions, and the actions are a function of the
 * checkpoint and seed only, not of the timing. At the end it prints tick work-time
 * percentiles, wake-up lateness, the deadline misses, and (unless --no-verify) checks that
 * every chunk equals, bit for bit, dia_policy_act on the same observation with the same
 * seed. Exit status 0 only if everything ran and verified.
 *
 * Nothing is allocated inside the loop: every buffer is made before the first tick. On a
 * real robot pass --rt-priority P (SCHED_FIFO priority P and mlockall; needs CAP_SYS_NICE /
 * an rtprio limit); without it the loop is an ordinary process and a loaded machine delays
 * it (the printed lateness and misses show by how much).
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include "dia.h"

#define NSEC_PER_SEC 1000000000LL
#define MAX_VERIFIED_CHUNKS 4096

static int64_t ts_ns(const struct timespec* t) {
  return (int64_t)t->tv_sec * NSEC_PER_SEC + t->tv_nsec;
}
static struct timespec ns_ts(int64_t ns) {
  struct timespec t;
  t.tv_sec = (time_t)(ns / NSEC_PER_SEC);
  t.tv_nsec = (long)(ns % NSEC_PER_SEC);
  return t;
}
static int64_t now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return ts_ns(&t);
}
/* This thread's CPU time: a tick's work without the time it was preempted. */
static int64_t cpu_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return ts_ns(&t);
}

static int cmp_i64(const void* a, const void* b) {
  const int64_t x = *(const int64_t*)a, y = *(const int64_t*)b;
  return (x > y) - (x < y);
}
/* Nearest-rank percentile of a sorted array. */
static int64_t pct(const int64_t* sorted, size_t n, double q) {
  size_t i = (size_t)(q * (double)(n - 1) + 0.5);
  if (i >= n) i = n - 1;
  return sorted[i];
}

/* ---- the toy plant: state s[obs_dim], s += dt * a (first min(Da, Do) dims), clipped ---- */
typedef struct {
  int obs_dim, cond_steps, action_dim;
  float* state;   /* obs_dim */
  float* history; /* cond_steps * obs_dim, oldest first */
} Plant;

static void plant_observe(Plant* p, float* obs) {
  /* Shift the history by one step and append the current state. */
  const int Do = p->obs_dim, To = p->cond_steps;
  memmove(p->history, p->history + Do, sizeof(float) * (size_t)(Do * (To - 1)));
  memcpy(p->history + Do * (To - 1), p->state, sizeof(float) * (size_t)Do);
  memcpy(obs, p->history, sizeof(float) * (size_t)(Do * To));
}
static void plant_apply(Plant* p, const float* action, double dt) {
  const int n = p->action_dim < p->obs_dim ? p->action_dim : p->obs_dim;
  for (int i = 0; i < n; ++i) {
    float v = p->state[i] + (float)(dt * 10.0) * action[i];
    p->state[i] = v > 1.0f ? 1.0f : (v < -1.0f ? -1.0f : v);
  }
}

/* --help: on stdout, exit 0; a usage error: on stderr, exit 2. */
static int usage(FILE* to, int status) {
  fprintf(to,
          "usage: anytime_controller POLICY.dia [--hz HZ] [--seconds S] [--steps-per-tick N] "
          "[--seed S] "
          "[--no-verify] [--rt-priority P]\n");
  return status;
}

static int fail_dia(const char* what, dia_status st) {
  fprintf(stderr, "anytime_controller: %s: %s: %s\n", what, dia_status_string(st),
          dia_last_error_message());
  return 1;
}

int main(int argc, char** argv) {
  const char* path = NULL;
  double hz = 500.0, seconds = 2.0;
  long steps_per_tick = 0; /* 0: ceil(K / act_steps) */
  unsigned long long seed = 0;
  int verify = 1;
  long rt_priority = 0; /* 0: ordinary scheduling */
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    char* end = NULL;
    if (!strcmp(a, "--hz") && i + 1 < argc) {
      hz = strtod(argv[++i], &end);
      if (*end || !(hz > 0.0) || hz > 100000.0) {
        fprintf(stderr, "anytime_controller: --hz must be a number in (0, 100000], got '%s'\n",
                argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--seconds") && i + 1 < argc) {
      seconds = strtod(argv[++i], &end);
      if (*end || !(seconds > 0.0) || seconds > 86400.0) {
        fprintf(stderr, "anytime_controller: --seconds must be a number in (0, 86400], got '%s'\n",
                argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--steps-per-tick") && i + 1 < argc) {
      steps_per_tick = strtol(argv[++i], &end, 10);
      if (*end || steps_per_tick < 1 || steps_per_tick > 100000) {
        fprintf(stderr, "anytime_controller: --steps-per-tick must be an integer >= 1, got '%s'\n",
                argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--seed") && i + 1 < argc) {
      seed = strtoull(argv[++i], &end, 10);
      if (*end) {
        fprintf(stderr, "anytime_controller: --seed must be an unsigned integer, got '%s'\n",
                argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--rt-priority") && i + 1 < argc) {
      rt_priority = strtol(argv[++i], &end, 10);
      if (*end || rt_priority < 1 || rt_priority > 99) {
        fprintf(stderr,
                "anytime_controller: --rt-priority must be an integer in [1, 99], got '%s'\n",
                argv[i]);
        return 2;
      }
    } else if (!strcmp(a, "--no-verify")) {
      verify = 0;
    } else if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      return usage(stdout, 0);
    } else if (a[0] != '-' && !path) {
      path = a;
    } else {
      return usage(stderr, 2);
    }
  }
  if (!path) return usage(stderr, 2);

  dia_policy* policy = NULL;
  dia_status st = dia_policy_load_file(path, &policy);
  if (st != DIA_OK) return fail_dia("loading the policy", st);
  dia_policy_info info;
  info.struct_size = sizeof info;
  if ((st = dia_policy_get_info(policy, &info)) != DIA_OK) return fail_dia("policy info", st);
  const int K = info.denoising_steps, Ta = info.act_steps, Da = info.action_dim;
  const size_t O = (size_t)info.cond_steps * (size_t)info.obs_dim;
  const size_t A = (size_t)info.horizon_steps * (size_t)Da;
  if (steps_per_tick == 0) steps_per_tick = (K + Ta - 1) / Ta;
  const int64_t period = (int64_t)llround(1e9 / hz);
  const double ticks_d = floor(hz * seconds + 0.5);
  if (ticks_d < 1 || ticks_d > 1e8) {
    fprintf(stderr, "anytime_controller: hz * seconds = %.0f ticks, must be in [1, 1e8]\n",
            ticks_d);
    return 2;
  }
  const size_t ticks = (size_t)ticks_d;

  dia_session_params params = dia_session_default_params();
  params.seed = seed;
  params.deterministic = 1;
  dia_session* session = NULL;
  if ((st = dia_session_create(policy, &params, &session)) != DIA_OK)
    return fail_dia("session", st);

  /* Every buffer before the loop. */
  Plant plant = {info.obs_dim, info.cond_steps, Da, calloc((size_t)info.obs_dim, sizeof(float)),
                 calloc(O, sizeof(float))};
  float* obs = calloc(O, sizeof(float));
  float* chunk = calloc(A, sizeof(float)); /* the chunk being executed */
  float* next = calloc(A, sizeof(float));  /* the chunk being computed */
  int64_t* work = calloc(ticks, sizeof(int64_t));
  int64_t* late = calloc(ticks, sizeof(int64_t));
  int64_t* cpu = calloc(ticks, sizeof(int64_t));
  float* v_obs = calloc((size_t)MAX_VERIFIED_CHUNKS * O, sizeof(float));
  float* v_act = calloc((size_t)MAX_VERIFIED_CHUNKS * A, sizeof(float));
  if (!plant.state || !plant.history || !obs || !chunk || !next || !work || !late || !cpu ||
      !v_obs || !v_act) {
    fprintf(stderr, "anytime_controller: out of memory for %zu ticks\n", ticks);
    return 1;
  }
  for (int i = 0; i < info.obs_dim; ++i) plant.state[i] = 0.1f * (float)(i % 5) - 0.2f;
  for (int t = 0; t < info.cond_steps; ++t)
    memcpy(plant.history + t * info.obs_dim, plant.state, sizeof(float) * (size_t)info.obs_dim);

  if (rt_priority > 0) {
    /* Page everything in and keep it there, then take a real-time priority. */
    struct sched_param sp;
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = (int)rt_priority;
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
      fprintf(stderr, "anytime_controller: mlockall: %s\n", strerror(errno));
      return 1;
    }
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
      fprintf(stderr,
              "anytime_controller: SCHED_FIFO priority %ld: %s (needs CAP_SYS_NICE or an rtprio "
              "limit)\n",
              rt_priority, strerror(errno));
      return 1;
    }
  }

  /* The first chunk before the loop (a robot holds still until it has one). */
  size_t chunks = 0;
  plant_observe(&plant, obs);
  if ((st = dia_policy_act(session, obs, O, chunk, A)) != DIA_OK)
    return fail_dia("first chunk", st);
  memcpy(v_obs, obs, sizeof(float) * O);
  memcpy(v_act, chunk, sizeof(float) * A);
  chunks = 1;

  int idx = 0;        /* next action of `chunk` to emit */
  int computing = 0;  /* a chain for `next` is in progress */
  int next_ready = 0; /* `next` holds a finished chunk */
  size_t misses = 0, underruns = 0, emitted = 0;
  const double dt = 1.0 / hz;
  int64_t deadline = now_ns() + period;
  for (size_t tick = 0; tick < ticks; ++tick) {
    /* Sleep until this tick's absolute start; EINTR just sleeps again. */
    const struct timespec wake = ns_ts(deadline - period);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, NULL) == EINTR) {
    }
    const int64_t t0 = now_ns(), c0 = cpu_ns();
    late[tick] = t0 - (deadline - period);

    plant_observe(&plant, obs);
    if (idx == Ta) { /* current chunk used up: switch to the next one */
      if (next_ready) {
        float* tmp = chunk;
        chunk = next;
        next = tmp;
        next_ready = 0;
        idx = 0;
      } else {
        ++underruns; /* not ready (steps per tick too small): repeat the last action */
        idx = Ta - 1;
      }
    }
    if (!computing && !next_ready) {
      if ((st = dia_policy_act_begin(session, obs, O)) != DIA_OK) return fail_dia("act_begin", st);
      if (chunks < MAX_VERIFIED_CHUNKS) memcpy(v_obs + chunks * O, obs, sizeof(float) * O);
      computing = 1;
    }
    plant_apply(&plant, chunk + (size_t)idx * (size_t)Da, dt); /* the tick's one action */
    ++idx;
    ++emitted;
    if (computing) {
      int32_t done = 0;
      if ((st = dia_policy_act_step(session, (int32_t)steps_per_tick, &done)) != DIA_OK)
        return fail_dia("act_step", st);
      if (done) {
        if ((st = dia_policy_act_end(session, next, A, NULL, 0)) != DIA_OK)
          return fail_dia("act_end", st);
        if (chunks < MAX_VERIFIED_CHUNKS) memcpy(v_act + chunks * A, next, sizeof(float) * A);
        ++chunks;
        computing = 0;
        next_ready = 1;
      }
    }

    const int64_t t1 = now_ns();
    work[tick] = t1 - t0;
    cpu[tick] = cpu_ns() - c0;
    if (t1 > deadline) ++misses; /* finished after this tick's period ended */
    deadline += period;          /* catch-up: a late tick's successor starts at once */
  }

  qsort(work, ticks, sizeof(int64_t), cmp_i64);
  qsort(late, ticks, sizeof(int64_t), cmp_i64);
  qsort(cpu, ticks, sizeof(int64_t), cmp_i64);
  printf(
      "policy: %s (K %d, act_steps %d, Ta*Da %zu), %.1f Hz, period %.1f us, %ld denoising steps "
      "per tick\n",
      path, K, Ta, A, hz, (double)period / 1e3, steps_per_tick);
  printf("ticks: %zu actions: %zu chunks: %zu\n", ticks, emitted, chunks);
  printf("tick work us: p50 %.1f p99 %.1f max %.1f\n", (double)pct(work, ticks, 0.50) / 1e3,
         (double)pct(work, ticks, 0.99) / 1e3, (double)work[ticks - 1] / 1e3);
  printf("tick cpu us: p50 %.1f p99 %.1f max %.1f\n", (double)pct(cpu, ticks, 0.50) / 1e3,
         (double)pct(cpu, ticks, 0.99) / 1e3, (double)cpu[ticks - 1] / 1e3);
  printf("wake-up lateness us: p50 %.1f p99 %.1f max %.1f\n", (double)pct(late, ticks, 0.50) / 1e3,
         (double)pct(late, ticks, 0.99) / 1e3, (double)late[ticks - 1] / 1e3);
  printf("deadline misses: %zu of %zu ticks; chunk underruns: %zu\n", misses, ticks, underruns);

  int rc = 0;
  if (verify) {
    /* Replay every recorded chunk's observation through plain dia_policy_act. */
    dia_session* ref = NULL;
    if ((st = dia_session_create(policy, &params, &ref)) != DIA_OK)
      return fail_dia("reference session", st);
    const size_t n = chunks < MAX_VERIFIED_CHUNKS ? chunks : MAX_VERIFIED_CHUNKS;
    size_t bad = 0;
    for (size_t c = 0; c < n; ++c) {
      if ((st = dia_policy_act(ref, v_obs + c * O, O, next, A)) != DIA_OK)
        return fail_dia("reference act", st);
      if (memcmp(next, v_act + c * A, sizeof(float) * A) != 0) ++bad;
    }
    dia_session_free(ref);
    if (bad) {
      printf("verify: %zu of %zu chunks DIFFER from dia_policy_act\n", bad, n);
      rc = 1;
    } else {
      printf("verify: %zu chunks bit-identical to dia_policy_act\n", n);
    }
  }
  free(plant.state);
  free(plant.history);
  free(obs);
  free(chunk);
  free(next);
  free(work);
  free(late);
  free(cpu);
  free(v_obs);
  free(v_act);
  dia_session_free(session);
  dia_policy_free(policy);
  return rc;
}
