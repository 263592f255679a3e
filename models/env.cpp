#include "models/env.h"

#include <cmath>
#include <stdexcept>

#include "models/avoid/avoid_env.h"
#include "models/kitchen/kitchen_arm_env.h"
#include "models/kitchen/kitchen_env.h"
#include "models/lift/lift_env.h"
#include "models/state_io.h"

namespace dia::models {

std::unique_ptr<Env> make_env(const std::string& task, const EnvOptions& options) {
  if (task == "avoid") return std::make_unique<AvoidEnv>(options);
  if (task == "lift") return std::make_unique<LiftEnv>(options);
  if (task == "kitchen" || task == "kitchen_mixed") {
    // models/README.md "Kitchen on the arm": the Panda by default, the floating gripper on
    // request (the gripper study's task).
    if (options.robot == "panda") return std::make_unique<KitchenArmEnv>(task, options);
    if (options.robot == "gripper") return std::make_unique<KitchenEnv>(task, options);
    throw std::invalid_argument("kitchen: unknown robot '" + options.robot + "' (panda or gripper)");
  }
  throw std::invalid_argument("unknown task '" + task + "' (known: avoid, lift, kitchen, kitchen_mixed)");
}

std::vector<std::string> available_tasks() { return {"avoid", "lift", "kitchen", "kitchen_mixed"}; }

namespace {
uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
}  // namespace

uint64_t derive_seed(uint64_t seed, uint64_t env_index, uint64_t episode_index) {
  // Chained hashing: each input is mixed before the next is added, so (s, i, e) and
  // (s, e, i) give unrelated seeds.
  return splitmix64(splitmix64(splitmix64(seed) ^ env_index) ^ episode_index);
}

// ---------------------------------------------------------------------------------------
ThreadPool::ThreadPool(int n_threads) {
  if (n_threads < 1) throw std::invalid_argument("ThreadPool needs at least 1 thread");
  for (int t = 1; t < n_threads; ++t) workers_.emplace_back([this] { worker_loop(); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    stop_ = true;
  }
  cv_start_.notify_all();
  for (auto& w : workers_) w.join();
}

void ThreadPool::worker_loop() {
  uint64_t seen = 0;
  for (;;) {
    {
      std::unique_lock<std::mutex> lk(mu_);
      cv_start_.wait(lk, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
    }
    drain();
  }
}

void ThreadPool::drain() {
  for (;;) {
    int i;
    const std::function<void(int)>* fn;
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (next_ >= job_n_) return;
      i = next_++;
      fn = job_;
    }
    std::exception_ptr err;
    try {
      (*fn)(i);
    } catch (...) {
      err = std::current_exception();
    }
    std::lock_guard<std::mutex> lk(mu_);
    if (err) errors_[static_cast<std::size_t>(i)] = err;
    if (++finished_ == job_n_) cv_done_.notify_all();
  }
}

void ThreadPool::run(int n, const std::function<void(int)>& fn) {
  if (n <= 0) return;
  {
    std::lock_guard<std::mutex> lk(mu_);
    job_ = &fn;
    job_n_ = n;
    next_ = 0;
    finished_ = 0;
    errors_.assign(static_cast<std::size_t>(n), nullptr);
    ++generation_;
  }
  cv_start_.notify_all();
  drain();  // the caller works too
  std::unique_lock<std::mutex> lk(mu_);
  cv_done_.wait(lk, [&] { return finished_ == job_n_; });
  job_ = nullptr;
  job_n_ = 0;
  next_ = 0;
  for (auto& e : errors_) {
    if (e) {
      std::exception_ptr first = e;
      errors_.clear();
      lk.unlock();
      std::rethrow_exception(first);
    }
  }
}

// ---------------------------------------------------------------------------------------
VecEnv::VecEnv(const std::string& task, int n_envs, int n_threads, const EnvOptions& options)
    : task_(task), pool_(n_threads) {
  if (n_envs < 1) throw std::invalid_argument("VecEnv needs n_envs >= 1");
  envs_.reserve(static_cast<std::size_t>(n_envs));
  for (int i = 0; i < n_envs; ++i) envs_.push_back(make_env(task, options));
  obs_dim_ = envs_.front()->obs_dim();
  action_dim_ = envs_.front()->action_dim();
  episode_index_.assign(static_cast<std::size_t>(n_envs), 0);
}

std::vector<float> VecEnv::reset_all(uint64_t seed) {
  seed_ = seed;
  const int n = num_envs();
  std::vector<float> obs(static_cast<std::size_t>(n) * obs_dim_);
  pool_.run(n, [&](int i) {
    episode_index_[static_cast<std::size_t>(i)] = 0;
    const auto o = envs_[static_cast<std::size_t>(i)]->reset(derive_seed(seed, i, 0));
    std::copy(o.begin(), o.end(), obs.begin() + static_cast<std::ptrdiff_t>(i) * obs_dim_);
  });
  was_reset_ = true;
  return obs;
}

void VecEnv::step_chunks(const float* actions, std::size_t n_values, int act_steps,
                         ChunkResults& out) {
  if (!was_reset_) throw std::logic_error("VecEnv::step_chunks called before reset_all");
  if (act_steps < 1) throw std::invalid_argument("act_steps must be >= 1");
  const int n = num_envs();
  const std::size_t per_env = static_cast<std::size_t>(act_steps) * action_dim_;
  const std::size_t expected = per_env * static_cast<std::size_t>(n);
  if (n_values != expected || (n_values > 0 && actions == nullptr)) {
    throw std::invalid_argument("step_chunks: expected " + std::to_string(n) + " x " +
                                std::to_string(act_steps) + " x " +
                                std::to_string(action_dim_) + " = " +
                                std::to_string(expected) + " action values, got " +
                                std::to_string(n_values));
  }
  // Validate everything before stepping anything, so a bad batch leaves every env as it was.
  for (std::size_t k = 0; k < n_values; ++k) {
    if (!std::isfinite(actions[k])) {
      throw std::invalid_argument("step_chunks: non-finite action value at env " +
                                  std::to_string(k / per_env) + ", step " +
                                  std::to_string((k % per_env) / action_dim_) + ", dim " +
                                  std::to_string(k % action_dim_));
    }
  }
  const std::size_t nobs = static_cast<std::size_t>(n) * obs_dim_;
  out.obs.resize(nobs);
  out.final_obs.resize(nobs);
  out.reward.assign(n, 0.0);
  out.terminated.assign(n, 0);
  out.truncated.assign(n, 0);
  out.done.assign(n, 0);
  out.steps_executed.assign(n, 0);
  out.best_step_reward.assign(n, 0.0);
  out.success.assign(n, 0);
  out.infos.resize(static_cast<std::size_t>(n));

  pool_.run(n, [&](int i) {
    const auto ui = static_cast<std::size_t>(i);
    Env& env = *envs_[ui];
    auto& infos = out.infos[ui];
    infos.clear();
    double sum = 0.0, best = -INFINITY;
    bool term = false, trunc = false, succ = false;
    std::vector<float> last;
    // DPPO MultiStep: the chunk's actions in order, stop once the episode has ended.
    for (int s = 0; s < act_steps; ++s) {
      StepResult r = env.step(actions + ui * per_env + static_cast<std::size_t>(s) * action_dim_,
                              static_cast<std::size_t>(action_dim_));
      sum += r.reward;
      best = std::max(best, r.reward);
      succ = succ || r.info.success;
      infos.push_back(r.info);
      last = std::move(r.obs);
      term = r.terminated;
      trunc = r.truncated;
      if (term || trunc) break;
    }
    const auto off = static_cast<std::ptrdiff_t>(ui * obs_dim_);
    std::copy(last.begin(), last.end(), out.final_obs.begin() + off);
    if (term || trunc) {
      // Auto-reset (DPPO's reset_within_step): the next obs is the new episode's first.
      const uint64_t e = ++episode_index_[ui];
      last = env.reset(derive_seed(seed_, ui, e));
    }
    std::copy(last.begin(), last.end(), out.obs.begin() + off);
    out.reward[ui] = sum;
    out.terminated[ui] = term;
    out.truncated[ui] = trunc;
    out.done[ui] = term || trunc;
    out.steps_executed[ui] = static_cast<int>(infos.size());
    out.best_step_reward[ui] = best;
    out.success[ui] = succ;
  });
}

// ---------------------------------------------------------------------------------------
std::vector<uint8_t> VecEnv::save_state() const {
  state::Writer w(state::kVecEnvMagic, task_);
  w.u64(envs_.size());
  w.i64(max_episode_steps());
  w.u64(seed_);
  w.u64(was_reset_ ? 1 : 0);
  for (uint64_t e : episode_index_) w.u64(e);
  for (const auto& env : envs_) w.bytes(env->save_state());
  return w.finish();
}

void VecEnv::restore_state(const uint8_t* data, std::size_t size) {
  state::Reader r(data, size, state::kVecEnvMagic, task_, "VecEnv(" + task_ + "): restore_state");
  const uint64_t n = r.u64();
  if (n != envs_.size()) {
    r.fail("the state holds " + std::to_string(n) + " envs, this VecEnv has " +
           std::to_string(envs_.size()));
  }
  const int64_t max_steps = r.i64();
  if (max_steps != max_episode_steps()) {
    r.fail("the state's episode length is " + std::to_string(max_steps) + ", this VecEnv's " +
           std::to_string(max_episode_steps()));
  }
  const uint64_t seed = r.u64();
  const uint64_t reset = r.u64();
  if (reset > 1) r.fail("bad reset flag");
  std::vector<uint64_t> episodes(envs_.size());
  for (auto& e : episodes) e = r.u64();
  std::vector<std::vector<uint8_t>> states(envs_.size());
  for (auto& b : states) b = r.bytes();
  r.expect_end();
  // Each env validates its buffer before changing anything; if env i rejects its buffer,
  // envs 0..i-1 are put back from a backup (which cannot fail) and the error propagates.
  std::vector<std::vector<uint8_t>> backup(envs_.size());
  for (std::size_t i = 0; i < envs_.size(); ++i) backup[i] = envs_[i]->save_state();
  for (std::size_t i = 0; i < envs_.size(); ++i) {
    try {
      envs_[i]->restore_state(states[i]);
    } catch (const std::invalid_argument& e) {
      for (std::size_t j = 0; j < i; ++j) envs_[j]->restore_state(backup[j]);
      throw std::invalid_argument("VecEnv(" + task_ + "): restore_state: env " +
                                  std::to_string(i) + ": " + e.what());
    }
  }
  seed_ = seed;
  was_reset_ = reset != 0;
  episode_index_ = std::move(episodes);
}

}  // namespace dia::models
