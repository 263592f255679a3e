/* A tiny deterministic environment in plain C for the training-ABI tests: a point in the
 * plane driven by 2-d velocity actions towards a goal, observation (x, y, goal_x, goal_y),
 * reward -|p - goal| per step, episodes truncated after `max_steps` env steps, stepped
 * with DPPO's chunk semantics (sum of rewards over the executed steps, auto-reset). */
#ifndef DIA_TESTS_TOY_ENV_H_
#define DIA_TESTS_TOY_ENV_H_

#include <math.h>
#include <stdint.h>
#include <string.h>

typedef struct toy_env {
  int n, max_steps;
  float p[64][2], goal[64][2];
  int elapsed[64];
  uint32_t episodes[64];
} toy_env;

static void toy_reset_one(toy_env* e, int i) {
  const uint32_t k = e->episodes[i]++ * 7u + (uint32_t)i * 13u;
  e->p[i][0] = 0.1f * (float)(k % 5) - 0.2f;
  e->p[i][1] = 0.05f * (float)(k % 3);
  e->goal[i][0] = (k % 2) ? 0.5f : -0.5f;
  e->goal[i][1] = 0.5f;
  e->elapsed[i] = 0;
}

static void toy_obs(const toy_env* e, int i, float* o) {
  o[0] = e->p[i][0];
  o[1] = e->p[i][1];
  o[2] = e->goal[i][0];
  o[3] = e->goal[i][1];
}

static void toy_init(toy_env* e, int n, int max_steps, float* obs) {
  memset(e, 0, sizeof *e);
  e->n = n;
  e->max_steps = max_steps;
  for (int i = 0; i < n; ++i) {
    toy_reset_one(e, i);
    toy_obs(e, i, obs + 4 * i);
  }
}

/* actions[n x horizon x 2]; executes act_steps rows. */
static void toy_step(toy_env* e, const float* actions, int horizon, int act_steps, double* rewards,
                     uint8_t* terminated, uint8_t* truncated, float* next_obs, float* final_obs,
                     int32_t* steps) {
  for (int i = 0; i < e->n; ++i) {
    rewards[i] = 0;
    terminated[i] = truncated[i] = 0;
    steps[i] = 0;
    for (int s = 0; s < act_steps; ++s) {
      const float* a = actions + ((size_t)i * horizon + s) * 2;
      e->p[i][0] += 0.05f * a[0];
      e->p[i][1] += 0.05f * a[1];
      const double dx = e->p[i][0] - e->goal[i][0], dy = e->p[i][1] - e->goal[i][1];
      rewards[i] -= sqrt(dx * dx + dy * dy);
      ++steps[i];
      if (++e->elapsed[i] >= e->max_steps) {
        truncated[i] = 1;
        break;
      }
    }
    toy_obs(e, i, final_obs + 4 * i);
    if (truncated[i]) toy_reset_one(e, i);
    toy_obs(e, i, next_obs + 4 * i);
  }
}

#endif
