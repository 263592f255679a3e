// The training C ABI (include/dia_train.h) over dia::finetune::Finetuner in its
// caller-driven mode (EnvSource::kExternal; trainer/finetune/finetune.h).
//
// Every entry point checks sizes and finiteness itself (so each refusal has its own status
// and happens before the trainer is touched), catches every exception (nothing unwinds
// into C) and reports through a status plus a thread-local message. Policies cross into
// libdia.so as checkpoint bytes (dia_policy_serialize / dia_policy_load_buffer), so a
// dia_policy is always libdia's own object.
#include "dia_train.h"

#include <cfloat>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "dia.h"
#include "models/env.h"
#include "runtime/checkpoint/checkpoint.h"
#include "trainer/config/config.h"
#include "trainer/finetune/finetune.h"
#include "trainer/finetune/run_dir.h"
#include "trainer/finetune/run_state.h"

namespace ft = dia::finetune;

struct dia_trainer {
  std::unique_ptr<ft::RunDirLock> lock;  // held while the trainer writes its run directory
  std::unique_ptr<ft::Finetuner> trainer;
};

struct dia_task_env {
  std::unique_ptr<dia::models::VecEnv> venv;
  std::vector<float> exec;
  dia::models::ChunkResults cr;
};

namespace {

constexpr size_t kMessageSize = 2048;
thread_local char t_message[kMessageSize] = "";

dia_status set_error(dia_status status, const char* fmt, ...) __attribute__((format(printf, 2, 3)));
dia_status set_error(dia_status status, const char* fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(t_message, kMessageSize, fmt, ap);
  va_end(ap);
  return status;
}

// The status of an exception thrown by the trainer, its message set.
dia_status from_exception(const char* call) {
  try {
    throw;
  } catch (const ft::CallOrderError& e) {
    return set_error(DIA_ERR_CALL_ORDER, "%s: %s", call, e.what());
  } catch (const ft::TrainerFailedError& e) {
    return set_error(DIA_ERR_TRAINER_FAILED, "%s: %s", call, e.what());
  } catch (const ft::NonFiniteError& e) {
    return set_error(DIA_ERR_NON_FINITE, "%s: %s (the trainer has failed)", call, e.what());
  } catch (const std::bad_alloc&) {
    return set_error(DIA_ERR_OUT_OF_MEMORY, "%s: out of memory", call);
  } catch (const std::invalid_argument& e) {
    return set_error(DIA_ERR_INVALID_ARGUMENT, "%s: %s", call, e.what());
  } catch (const std::exception& e) {
    return set_error(DIA_ERR_INVALID_ARGUMENT, "%s: %s", call, e.what());
  } catch (...) {
    return set_error(DIA_ERR_INVALID_ARGUMENT, "%s: unknown error", call);
  }
}

struct Shapes {
  size_t N, O, A;  // envs, floats of one observation, floats of one chunk
};
Shapes shapes(const ft::Finetuner& t) {
  const auto& d = t.dims();
  return {static_cast<size_t>(t.config().n_envs), static_cast<size_t>(d.cond_steps) * d.obs_dim,
          static_cast<size_t>(d.horizon_steps) * d.action_dim};
}

// The first NaN/Inf of a[n] (rows of `row` floats) into the message; false if all finite.
bool non_finite(const char* call, const char* what, const float* a, size_t n, size_t row) {
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(a[i])) {
      set_error(DIA_ERR_NON_FINITE, "%s: %s of env %zu, value %zu is %g (nothing was recorded)",
                call, what, i / row, i % row, static_cast<double>(a[i]));
      return true;
    }
  return false;
}

dia_status check_len(const char* call, const char* what, size_t got, size_t want,
                     const char* shape) {
  if (got == want) return DIA_OK;
  return set_error(DIA_ERR_SIZE_MISMATCH, "%s: %s has %zu floats, expected %zu (%s)", call, what,
                   got, want, shape);
}

dia_status load_base(const char* path, const dia_policy* policy, dia::PolicyModel* out) {
  std::string err;
  if (path) {
    // The loader's status is dia::Status, defined from the DIA_* constants (runtime/status.h):
    // io, bad checkpoint, unsupported or out of memory pass through as they are.
    const dia::Status s = dia::checkpoint::read_file_with_status(path, out, &err);
    if (s == dia::Status::kOk) return DIA_OK;
    return set_error(static_cast<dia_status>(static_cast<int>(s)), "dia_trainer_create: %s", err.c_str());
  }
  size_t size = 0;
  dia_status st = dia_policy_serialize(policy, nullptr, 0, &size);
  if (st != DIA_OK && st != DIA_ERR_SIZE_MISMATCH)
    return set_error(st, "dia_trainer_create: base_policy: %s", dia_last_error_message());
  std::vector<uint8_t> bytes(size);
  st = dia_policy_serialize(policy, bytes.data(), bytes.size(), &size);
  if (st != DIA_OK)
    return set_error(st, "dia_trainer_create: base_policy: %s", dia_last_error_message());
  if (!dia::checkpoint::parse(bytes.data(), size, out, &err))
    return set_error(DIA_ERR_BAD_CHECKPOINT, "dia_trainer_create: base_policy: %s", err.c_str());
  return DIA_OK;
}

void fill_metrics(const ft::IterationMetrics& m, dia_trainer_metrics* out) {
  if (!out || out->struct_size == 0) return;
  dia_trainer_metrics f;
  std::memset(&f, 0, sizeof f);
  f.struct_size = out->struct_size;
  f.itr = m.itr;
  f.train_episodes = m.train_episodes;
  f.env_steps = m.env_steps;
  f.train_return = m.train_return;
  f.train_success = m.train_success;
  f.train_time_to_success = m.train_time_to_success;
  f.eval_return = m.eval_return;
  f.eval_success = m.eval_success;
  f.approx_kl = m.approx_kl;
  f.clipfrac = m.clipfrac;
  f.ratio = m.ratio;
  f.pg_loss = m.pg_loss;
  f.v_loss = m.v_loss;
  f.explained_variance = m.explained_variance;
  f.adv_out_std = m.adv_out_std;
  f.adv_in_std = m.adv_in_std;
  f.c_b = m.c_b;
  f.adv_in_out_corr = m.adv_in_out_corr;
  f.q_return_corr = m.q_return_corr;
  f.q_sd_ratio = m.q_sd_ratio;
  f.q_loss = m.q_loss;
  f.vk_loss = m.vk_loss;
  f.minibatches = m.minibatches;
  f.actor_lr = m.actor_lr;
  f.critic_lr = m.critic_lr;
  f.t_rollout = m.t_rollout;
  f.t_advantage = m.t_advantage;
  f.t_update = m.t_update;
  f.t_critics = m.t_critics;
  f.t_eval = m.t_eval;
  f.t_total = m.t_total;
  std::memcpy(out, &f, std::min(out->struct_size, sizeof f));
}

}  // namespace

extern "C" {

const char* dia_trainer_last_error_message(void) { return t_message; }

// Returned by value in two registers while it is 16 bytes (LP64); a larger struct would be
// returned through memory, which a program built against the 16-byte header does not
// provide: the size is frozen (include/dia_train.h).
static_assert(sizeof(void*) != 8 || sizeof(dia_trainer_params) == 16,
              "dia_trainer_params must keep its size: see include/dia_train.h");

dia_trainer_params dia_trainer_default_params(void) {
  dia_trainer_params p;
  std::memset(&p, 0, sizeof p);
  p.struct_size = sizeof p;
  return p;
}

dia_status dia_trainer_create(const char* config_yaml, const char* base_policy_path,
                              const dia_policy* base_policy, int32_t n_envs,
                              const dia_trainer_params* params, dia_trainer** out_trainer) {
  if (!out_trainer)
    return set_error(DIA_ERR_NULL_ARGUMENT, "dia_trainer_create: out_trainer is NULL");
  *out_trainer = nullptr;
  if (!config_yaml)
    return set_error(DIA_ERR_NULL_ARGUMENT, "dia_trainer_create: config_yaml is NULL");
  if (base_policy_path && base_policy)
    return set_error(DIA_ERR_INVALID_ARGUMENT,
                     "dia_trainer_create: give base_policy_path or base_policy, not both");
  if (n_envs < 1 || n_envs > 1 << 20)
    return set_error(DIA_ERR_INVALID_ARGUMENT,
                     "dia_trainer_create: n_envs is %d, must be in [1, 2^20]", n_envs);
  const dia_trainer_params defaults = dia_trainer_default_params();
  if (!params) params = &defaults;
  if (params->struct_size < sizeof(dia_trainer_params))
    return set_error(DIA_ERR_SIZE_MISMATCH,
                     "dia_trainer_create: params->struct_size is %zu, expected %zu",
                     params->struct_size, sizeof(dia_trainer_params));
  try {
    std::vector<std::string> ov = {"env.n_envs=" + std::to_string(n_envs)};
    if (base_policy_path) ov.push_back(std::string("base_policy_path=") + base_policy_path);
    if (base_policy) ov.push_back("base_policy_path=(a dia_policy given to dia_trainer_create)");
    const std::string run_dir = params->run_dir ? params->run_dir : "";
    if (!run_dir.empty()) ov.push_back("logdir=" + run_dir);
    auto c = dia::config::Config::from_string(config_yaml, ov, "config_yaml");
    ft::FinetuneConfig cfg = ft::load_finetune_config(c);
    const std::string text = c.dump();
    cfg.logdir = run_dir;
    dia::PolicyModel base;
    if (base_policy_path || base_policy) {
      const dia_status st = load_base(base_policy_path, base_policy, &base);
      if (st != DIA_OK) return st;
    } else {
      const dia_status st = load_base(cfg.base_policy_path.c_str(), nullptr, &base);
      if (st != DIA_OK) return st;
    }
    auto h = std::make_unique<dia_trainer>();
    if (!run_dir.empty()) {
      // As `dia finetune`: the path checks and the refusal of a used directory before
      // anything is written, so a refused directory stays untouched.
      ft::check_run_dir_path(run_dir);
      ft::check_fresh_run_dir(run_dir, ft::ExistingRun::kRefuse);
    }
    // Built before the run directory is prepared: a config that does not fit the
    // checkpoint leaves the directory as it was (no marker), so a corrected retry works.
    h->trainer =
        std::make_unique<ft::Finetuner>(cfg, std::move(base), text, ft::EnvSource::kExternal);
    if (!run_dir.empty()) {
      h->lock = std::make_unique<ft::RunDirLock>(run_dir);
      ft::prepare_fresh_run_dir(run_dir, ft::ExistingRun::kRefuse, *h->lock);
    }
    if (!run_dir.empty())
      ft::write_text_atomic((std::filesystem::path(run_dir) / "config.yaml").string(), text);
    *out_trainer = h.release();
    return DIA_OK;
  } catch (...) {
    return from_exception("dia_trainer_create");
  }
}

dia_status dia_trainer_resume(const char* run_dir, dia_trainer** out_trainer) {
  if (!run_dir || !out_trainer)
    return set_error(DIA_ERR_NULL_ARGUMENT, "dia_trainer_resume: run_dir or out_trainer is NULL");
  *out_trainer = nullptr;
  try {
    if (!ft::is_run_dir(run_dir))
      return set_error(DIA_ERR_IO,
                       "dia_trainer_resume: %s holds no dia run (no .dia_run, or config.yaml + "
                       "checkpoint/latest)",
                       run_dir);
    auto h = std::make_unique<dia_trainer>();
    h->lock = std::make_unique<ft::RunDirLock>(run_dir);
    h->trainer = ft::Finetuner::resume(run_dir, ft::EnvSource::kExternal);
    *out_trainer = h.release();
    return DIA_OK;
  } catch (...) {
    return from_exception("dia_trainer_resume");
  }
}

void dia_trainer_free(dia_trainer* trainer) { delete trainer; }

dia_status dia_trainer_get_info(const dia_trainer* trainer, dia_trainer_info* info) {
  if (!trainer || !info)
    return set_error(DIA_ERR_NULL_ARGUMENT, "dia_trainer_get_info: trainer or info is NULL");
  const size_t min_size = offsetof(dia_trainer_info, n_envs) + sizeof(int32_t);
  if (info->struct_size < min_size || info->struct_size > sizeof(dia_trainer_info))
    return set_error(DIA_ERR_SIZE_MISMATCH,
                     "dia_trainer_get_info: info->struct_size is %zu, expected %zu",
                     info->struct_size, sizeof(dia_trainer_info));
  const ft::Finetuner& t = *trainer->trainer;
  const auto& c = t.config();
  dia_trainer_info f;
  std::memset(&f, 0, sizeof f);
  f.struct_size = info->struct_size;
  f.n_envs = c.n_envs;
  f.obs_dim = t.dims().obs_dim;
  f.cond_steps = t.dims().cond_steps;
  f.action_dim = t.dims().action_dim;
  f.horizon_steps = c.horizon_steps;
  f.act_steps = c.act_steps;
  f.n_steps = c.n_steps;
  f.n_train_itr = c.n_train_itr;
  f.iteration = t.next_iteration();
  f.decision = t.decision();
  f.expects = static_cast<int32_t>(t.phase());
  f.failed = t.failed() ? 1 : 0;
  std::memcpy(info, &f, info->struct_size);
  return DIA_OK;
}

dia_status dia_trainer_act(dia_trainer* trainer, const float* obs, size_t obs_len, float* actions,
                           size_t actions_len) {
  constexpr const char* kCall = "dia_trainer_act";
  if (!trainer || !obs || !actions)
    return set_error(DIA_ERR_NULL_ARGUMENT, "%s: trainer, obs or actions is NULL", kCall);
  try {
    ft::Finetuner& t = *trainer->trainer;
    const Shapes s = shapes(t);
    dia_status st = check_len(kCall, "obs", obs_len, s.N * s.O, "n_envs x cond_steps x obs_dim");
    if (st != DIA_OK) return st;
    st = check_len(kCall, "actions", actions_len, s.N * s.A, "n_envs x horizon_steps x action_dim");
    if (st != DIA_OK) return st;
    if (t.failed() || t.phase() != ft::Finetuner::Phase::kAct) {
      t.act(obs, actions);  // throws the order / failed error with its message
      return DIA_OK;
    }
    if (non_finite(kCall, "obs", obs, s.N * s.O, s.O)) return DIA_ERR_NON_FINITE;
    t.act(obs, actions);
    return DIA_OK;
  } catch (...) {
    return from_exception(kCall);
  }
}

dia_status dia_trainer_observe(dia_trainer* trainer, size_t n_envs, const double* rewards,
                               const uint8_t* terminated, const uint8_t* truncated,
                               const float* next_obs, size_t next_obs_len,
                               const dia_trainer_observe_extras* extras) {
  constexpr const char* kCall = "dia_trainer_observe";
  if (!trainer || !rewards || !terminated || !truncated || !next_obs)
    return set_error(DIA_ERR_NULL_ARGUMENT,
                     "%s: trainer, rewards, terminated, truncated or next_obs is NULL", kCall);
  try {
    ft::Finetuner& t = *trainer->trainer;
    const Shapes s = shapes(t);
    if (n_envs != s.N)
      return set_error(DIA_ERR_SIZE_MISMATCH, "%s: n_envs is %zu, the trainer has %zu", kCall,
                       n_envs, s.N);
    dia_status st =
        check_len(kCall, "next_obs", next_obs_len, s.N * s.O, "n_envs x cond_steps x obs_dim");
    if (st != DIA_OK) return st;
    ft::ChunkOutcome o;
    o.reward = rewards;
    o.terminated = terminated;
    o.truncated = truncated;
    o.next_obs = next_obs;
    if (extras) {
      if (extras->struct_size < sizeof(dia_trainer_observe_extras))
        return set_error(DIA_ERR_SIZE_MISMATCH, "%s: extras->struct_size is %zu, expected %zu",
                         kCall, extras->struct_size, sizeof(dia_trainer_observe_extras));
      if (extras->final_obs) {
        st = check_len(kCall, "extras->final_obs", extras->final_obs_len, s.N * s.O,
                       "n_envs x cond_steps x obs_dim");
        if (st != DIA_OK) return st;
      }
      o.final_obs = extras->final_obs;
      static_assert(sizeof(int32_t) == sizeof(int), "int32_t arrays are passed as int");
      o.steps_executed = reinterpret_cast<const int*>(extras->steps_executed);
      o.success_step = reinterpret_cast<const int*>(extras->success_step);
    }
    if (t.failed() || t.phase() != ft::Finetuner::Phase::kObserve) {
      t.observe(o);  // throws the order / failed error with its message
      return DIA_OK;
    }
    for (size_t e = 0; e < s.N; ++e)
      if (!std::isfinite(rewards[e]) || std::fabs(rewards[e]) > FLT_MAX)  // stored as float32
        return set_error(
            DIA_ERR_NON_FINITE, "%s: the reward of env %zu is %g%s (nothing was recorded)", kCall,
            e, rewards[e], std::isfinite(rewards[e]) ? ", outside the float32 range" : "");
    if (non_finite(kCall, "next_obs", next_obs, s.N * s.O, s.O)) return DIA_ERR_NON_FINITE;
    if (o.final_obs && non_finite(kCall, "final_obs", o.final_obs, s.N * s.O, s.O))
      return DIA_ERR_NON_FINITE;
    t.observe(o);
    return DIA_OK;
  } catch (...) {
    return from_exception(kCall);
  }
}

dia_status dia_trainer_update(dia_trainer* trainer, dia_trainer_metrics* metrics) {
  constexpr const char* kCall = "dia_trainer_update";
  if (!trainer) return set_error(DIA_ERR_NULL_ARGUMENT, "%s: trainer is NULL", kCall);
  if (metrics && metrics->struct_size != 0 &&
      metrics->struct_size < offsetof(dia_trainer_metrics, itr) + sizeof(int32_t))
    return set_error(DIA_ERR_SIZE_MISMATCH, "%s: metrics->struct_size is %zu, expected %zu", kCall,
                     metrics->struct_size, sizeof(dia_trainer_metrics));
  ft::Finetuner& t = *trainer->trainer;
  const int before = t.next_iteration();
  try {
    fill_metrics(t.update(), metrics);
    return DIA_OK;
  } catch (...) {
    const dia_status st = from_exception(kCall);
    if (!t.failed() && t.next_iteration() == before + 1) {
      // The iteration is in; only writing the run directory failed.
      fill_metrics(t.metrics().back(), metrics);
      std::string m = t_message;
      return set_error(DIA_ERR_IO,
                       "%s (the iteration is counted; the run directory lags until the next write)",
                       m.c_str());
    }
    return st;
  }
}

dia_status dia_trainer_snapshot(const dia_trainer* trainer, dia_policy** out_policy) {
  if (!trainer || !out_policy)
    return set_error(DIA_ERR_NULL_ARGUMENT, "dia_trainer_snapshot: trainer or out_policy is NULL");
  *out_policy = nullptr;
  try {
    const ft::Finetuner& t = *trainer->trainer;
    if (t.failed())
      return set_error(DIA_ERR_TRAINER_FAILED, "dia_trainer_snapshot: the trainer failed earlier");
    const std::vector<uint8_t> bytes = dia::checkpoint::serialize(t.current_model());
    const dia_status st = dia_policy_load_buffer(bytes.data(), bytes.size(), out_policy);
    if (st != DIA_OK) return set_error(st, "dia_trainer_snapshot: %s", dia_last_error_message());
    return DIA_OK;
  } catch (...) {
    return from_exception("dia_trainer_snapshot");
  }
}

dia_status dia_trainer_save(const dia_trainer* trainer, const char* path) {
  if (!trainer || !path)
    return set_error(DIA_ERR_NULL_ARGUMENT, "dia_trainer_save: trainer or path is NULL");
  try {
    trainer->trainer->save_policy(path);
    return DIA_OK;
  } catch (const ft::TrainerFailedError& e) {
    return set_error(DIA_ERR_TRAINER_FAILED, "dia_trainer_save: %s", e.what());
  } catch (const std::bad_alloc&) {
    return set_error(DIA_ERR_OUT_OF_MEMORY, "dia_trainer_save: out of memory");
  } catch (const std::exception& e) {
    return set_error(DIA_ERR_IO, "dia_trainer_save: %s: %s", path, e.what());
  }
}

// ---- built-in tasks

dia_status dia_task_env_create(const dia_trainer* trainer, dia_task_env** out_env) {
  if (!trainer || !out_env)
    return set_error(DIA_ERR_NULL_ARGUMENT, "dia_task_env_create: trainer or out_env is NULL");
  *out_env = nullptr;
  try {
    const auto& c = trainer->trainer->config();
    const auto& d = trainer->trainer->dims();
    dia::models::EnvOptions eo;
    eo.max_episode_steps = c.max_episode_steps;
    eo.plant = c.plant;
    eo.timing = c.timing;
    eo.collision_check = c.collision_check;
    eo.robot = c.robot;
    auto h = std::make_unique<dia_task_env>();
    h->venv = std::make_unique<dia::models::VecEnv>(c.env_name, c.n_envs,
                                                    std::min(c.n_threads, c.n_envs), eo);
    if (h->venv->obs_dim() != d.obs_dim || h->venv->action_dim() != d.action_dim)
      return set_error(DIA_ERR_INVALID_ARGUMENT,
                       "dia_task_env_create: task %s has obs/action sizes %d/%d, the trainer %d/%d",
                       c.env_name.c_str(), h->venv->obs_dim(), h->venv->action_dim(), d.obs_dim,
                       d.action_dim);
    *out_env = h.release();
    return DIA_OK;
  } catch (...) {
    return from_exception("dia_task_env_create");
  }
}

void dia_task_env_free(dia_task_env* env) { delete env; }

dia_status dia_task_env_reset(dia_task_env* env, const dia_trainer* trainer, float* obs,
                              size_t obs_len) {
  if (!env || !trainer || !obs)
    return set_error(DIA_ERR_NULL_ARGUMENT, "dia_task_env_reset: env, trainer or obs is NULL");
  try {
    const size_t n = static_cast<size_t>(env->venv->num_envs()) * env->venv->obs_dim();
    const dia_status st = check_len("dia_task_env_reset", "obs", obs_len, n, "n_envs x obs_dim");
    if (st != DIA_OK) return st;
    const std::vector<float> o = env->venv->reset_all(trainer->trainer->env_reset_seed());
    std::copy(o.begin(), o.end(), obs);
    return DIA_OK;
  } catch (...) {
    return from_exception("dia_task_env_reset");
  }
}

dia_status dia_task_env_step(dia_task_env* env, const dia_trainer* trainer, const float* actions,
                             size_t actions_len, double* rewards, uint8_t* terminated,
                             uint8_t* truncated, float* next_obs, float* final_obs, size_t obs_len,
                             int32_t* steps_executed, int32_t* success_step) {
  constexpr const char* kCall = "dia_task_env_step";
  if (!env || !trainer || !actions || !rewards || !terminated || !truncated || !next_obs ||
      !final_obs || !steps_executed || !success_step)
    return set_error(DIA_ERR_NULL_ARGUMENT, "%s: an argument is NULL", kCall);
  try {
    const auto& c = trainer->trainer->config();
    const int N = env->venv->num_envs(), Do = env->venv->obs_dim(), Da = env->venv->action_dim();
    const size_t A = static_cast<size_t>(c.horizon_steps) * Da,
                 row = static_cast<size_t>(c.act_steps) * Da;
    dia_status st =
        check_len(kCall, "actions", actions_len, N * A, "n_envs x horizon_steps x action_dim");
    if (st != DIA_OK) return st;
    st = check_len(kCall, "obs_len", obs_len, static_cast<size_t>(N) * Do, "n_envs x obs_dim");
    if (st != DIA_OK) return st;
    env->exec.resize(N * row);
    for (int e = 0; e < N; ++e) std::copy_n(actions + e * A, row, env->exec.begin() + e * row);
    auto& cr = env->cr;
    env->venv->step_chunks(env->exec.data(), env->exec.size(), c.act_steps, cr);
    for (int e = 0; e < N; ++e) {
      rewards[e] = cr.reward[e];
      terminated[e] = cr.terminated[e];
      truncated[e] = cr.truncated[e];
      steps_executed[e] = cr.steps_executed[e];
      success_step[e] = -1;
      for (const auto& info : cr.infos[e])
        if (info.success) {
          success_step[e] = info.elapsed_steps;
          break;
        }
    }
    std::copy(cr.obs.begin(), cr.obs.end(), next_obs);
    std::copy(cr.final_obs.begin(), cr.final_obs.end(), final_obs);
    return DIA_OK;
  } catch (...) {
    return from_exception(kCall);
  }
}

}  // extern "C"
