// The environment interface the trainer uses (ARCHITECTURE.md "The trainer": a task is an
// interface with MuJoCo implementations in models/). Raw units everywhere: min-max scaling
// (SPEC section 1) belongs to the trainer and the checkpoint, not to the task.
//
// Thread rules: one Env instance is used by one thread at a time. Instances share the
// compiled mjModel of their task (immutable), each owns its mjData. VecEnv steps its
// instances on its own thread pool; its results never depend on the thread count.
#pragma once

#include <array>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace dia::models {

// What one env step reports besides observation and reward. Fields a task does not use
// keep their defaults.
struct StepInfo {
  // The task's per-step success condition holds after this step (Avoid: reward reached
  // best_reward_threshold_for_success, i.e. mode 5 latched and y > 0.4; Lift: the cube
  // is 0.04 above the table top).
  bool success = false;
  // Avoid: a rod-obstacle MuJoCo contact exists after any substep of this step.
  bool collision = false;
  // Avoid: any collision so far in the episode (this step included), the latched flag
  // that drives the permanent -0.1 penalty.
  bool collided = false;
  // Avoid: latched mode per row (row 1: 0/1, row 2: 2/3/4, row 3: 5..8), -1 = not yet.
  std::array<int8_t, 3> modes{{-1, -1, -1}};
  // Actual end-effector planar position (Avoid: rod; Lift: gripper centre x, y).
  float eef_x = 0.f, eef_y = 0.f;
  // Env steps taken since reset, this one included.
  int elapsed_steps = 0;
  // Kitchen: the subtasks completed so far, bit e for D4RL element e (models/kitchen). A
  // step's new bits, in element order, are the order the env records its completions in.
  uint32_t completed = 0;
  // Kitchen: the simulation diverged in this step (MuJoCo's bad-state warnings), so the env
  // ended the episode (terminated, reward 0) with the state from before the step.
  bool diverged = false;
};

struct StepResult {
  std::vector<float> obs;  // obs_dim values, raw units
  double reward = 0.0;
  bool terminated = false;  // the task ended the episode (neither task does today)
  bool truncated = false;   // elapsed_steps reached max_episode_steps
  StepInfo info;
};

struct EnvOptions {
  // 0 = the task's own episode length (Avoid 100, Lift 300). Demonstrators use longer
  // episodes (Avoid demos run up to 200 steps).
  int max_episode_steps = 0;
  // Avoid only (models/README.md "Avoid"; Lift ignores them):
  // plant "tracking" (D3IL's lagging Cartesian tracking, fitted) or "stiff" (a near-ideal
  // servo); timing "d3il" (a step returns the observation and reward of the state before
  // its substeps, as D3IL's gym wrapper does) or "post" (those of the state after them);
  // collision_check "step" (contacts at step boundaries, D3IL) or "substep" (after every
  // 1 ms substep).
  std::string plant = "tracking";
  std::string timing = "d3il";
  std::string collision_check = "step";
  // Kitchen only (models/README.md "Kitchen on the arm"): "panda" (D4RL's Franka with its
  // 9-D joint-velocity action, 60-D observation) or "gripper" (the floating-gripper
  // Kitchen of the earlier study, 4-D action, 29-D observation).
  std::string robot = "panda";
};

class Env {
 public:
  virtual ~Env() = default;
  virtual const std::string& name() const = 0;  // "avoid", "lift", "kitchen", "kitchen_mixed"
  virtual int obs_dim() const = 0;
  virtual int action_dim() const = 0;
  virtual int max_episode_steps() const = 0;
  // DPPO's env.best_reward_threshold_for_success: an episode succeeds when its best chunk
  // reward / act_steps reaches it (Avoid 2, Lift 1).
  virtual double best_reward_threshold_for_success() const = 0;
  // How the trainer counts an episode as a success when the config sets no
  // best_reward_threshold_for_success (an explicit threshold always means DPPO's chunk
  // criterion). Avoid and Lift: kBestChunkReward, DPPO's. Kitchen: kStepSuccess, some
  // executed step had StepInfo::success (all four targets complete): a chunk's reward
  // counts subtasks, so no threshold on it can say "all four" (models/README.md "Kitchen").
  enum class SuccessCriterion { kBestChunkReward, kStepSuccess };
  virtual SuccessCriterion success_criterion() const { return SuccessCriterion::kBestChunkReward; }
  // Starts an episode. The seed drives the task's randomisation (Lift: cube size, pose);
  // the same seed gives a bit-identical episode for the same actions.
  virtual std::vector<float> reset(uint64_t seed) = 0;
  // One env step. Throws std::invalid_argument if action_size != action_dim() or any
  // value is not finite, std::logic_error if called before reset() or after the episode
  // was truncated/terminated.
  virtual StepResult step(const float* action, std::size_t action_size) = 0;
  StepResult step(const std::vector<float>& action) { return step(action.data(), action.size()); }
  // The current observation (as last returned by reset/step).
  virtual std::vector<float> observation() const = 0;
  // Whether the episode has ended (step() would throw).
  virtual bool done() const = 0;
  // Everything later steps depend on, as bytes (models/README.md "Saving and restoring an
  // env"): the simulation state (MuJoCo mjData's qpos, qvel, act, qacc_warmstart, ctrl,
  // time, applied forces, mocap, userdata, warning counters), what the task changes in its
  // model per episode, and the task's own fields. restore_state() of that buffer into an
  // env of the same task and episode length (this one or a fresh instance, in any process
  // on the same build) makes later reset/step/observation calls bit-identical to those of
  // the saved env. restore_state() throws std::invalid_argument naming the mismatch (bad
  // magic or checksum, truncated, another task, sizes, episode length) and then leaves
  // the env unchanged.
  virtual std::vector<uint8_t> save_state() const = 0;
  virtual void restore_state(const uint8_t* data, std::size_t size) = 0;
  void restore_state(const std::vector<uint8_t>& b) { restore_state(b.data(), b.size()); }
};

// task: "avoid", "lift", "kitchen" or "kitchen_mixed" (Kitchen's two target sets). Throws std::invalid_argument naming the task otherwise.
std::unique_ptr<Env> make_env(const std::string& task, const EnvOptions& options = {});
// The tasks make_env knows.
std::vector<std::string> available_tasks();

// Deterministic seed derivation used by VecEnv (splitmix64 over the inputs): env i of a
// reset_all(seed) starts its e-th episode (e = 0 at reset_all, +1 per auto-reset) with
// derive_seed(seed, i, e).
uint64_t derive_seed(uint64_t seed, uint64_t env_index, uint64_t episode_index);

// A small persistent thread pool: run(n, fn) calls fn(i) for i in [0, n) on the workers
// and the calling thread, and returns when all are done. Exceptions thrown by fn are
// rethrown (the first by index) on the caller.
class ThreadPool {
 public:
  explicit ThreadPool(int n_threads);  // n_threads total, the caller included; >= 1
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  int num_threads() const { return static_cast<int>(workers_.size()) + 1; }
  void run(int n, const std::function<void(int)>& fn);

 private:
  void worker_loop();
  void drain();  // claims and runs indices of the current job until none is left
  std::vector<std::thread> workers_;
  std::mutex mu_;
  std::condition_variable cv_start_, cv_done_;
  const std::function<void(int)>* job_ = nullptr;
  int job_n_ = 0;
  int next_ = 0;       // next index to claim (guarded by mu_)
  int finished_ = 0;   // indices finished (guarded by mu_)
  uint64_t generation_ = 0;
  bool stop_ = false;
  std::vector<std::exception_ptr> errors_;
};

// The result of VecEnv::step_chunks, row-major per env (N = num_envs()).
struct ChunkResults {
  // Next observation, N x obs_dim. For an env whose episode ended in this chunk, this is
  // the first observation of its next episode (auto-reset, DPPO's reset_within_step).
  std::vector<float> obs;
  // The finished episode's last observation, N x obs_dim; equals obs where done[i] == 0.
  std::vector<float> final_obs;
  std::vector<double> reward;         // N: sum of the env rewards over the executed steps
  std::vector<uint8_t> terminated;    // N
  std::vector<uint8_t> truncated;     // N
  std::vector<uint8_t> done;          // N: terminated || truncated (the episode ended)
  std::vector<int> steps_executed;    // N: 1..act_steps (fewer if the episode ended early)
  std::vector<double> best_step_reward;  // N: max env reward over the executed steps
  std::vector<uint8_t> success;       // N: any executed step had info.success
  // N x steps_executed[i]: the StepInfo of every executed step (eef path, modes, ...).
  std::vector<std::vector<StepInfo>> infos;
};

// N instances of one task. Env i is stepped by exactly one thread per call and seeded
// from (seed, i, episode) only, so results are bit-identical for any thread count.
class VecEnv {
 public:
  VecEnv(const std::string& task, int n_envs, int n_threads, const EnvOptions& options = {});
  int num_envs() const { return static_cast<int>(envs_.size()); }
  int num_threads() const { return pool_.num_threads(); }
  int obs_dim() const { return obs_dim_; }
  int action_dim() const { return action_dim_; }
  int max_episode_steps() const { return envs_.front()->max_episode_steps(); }
  double best_reward_threshold_for_success() const {
    return envs_.front()->best_reward_threshold_for_success();
  }
  Env::SuccessCriterion success_criterion() const { return envs_.front()->success_criterion(); }
  const Env& env(int i) const { return *envs_.at(static_cast<std::size_t>(i)); }

  // Resets every env (env i with derive_seed(seed, i, 0)); returns N x obs_dim.
  std::vector<float> reset_all(uint64_t seed);
  // Executes each env's chunk with DPPO's MultiStep semantics: the act_steps actions run
  // in order, stopping early when the episode ends; the chunk reward is the sum; an env
  // whose episode ended is reset (next seed of its stream) and its next obs is the reset
  // obs. actions: N x act_steps x action_dim floats, row-major; n_values must equal that.
  // Throws std::invalid_argument on a size mismatch or a non-finite action (before any
  // env is stepped), std::logic_error before reset_all().
  void step_chunks(const float* actions, std::size_t n_values, int act_steps, ChunkResults& out);
  ChunkResults step_chunks(const std::vector<float>& actions, int act_steps) {
    ChunkResults r;
    step_chunks(actions.data(), actions.size(), act_steps, r);
    return r;
  }

  // Every env's save_state() plus the VecEnv's own bookkeeping (reset_all seed, per-env
  // episode index, whether reset_all ran): restore_state() into a VecEnv of the same task,
  // env count and episode length continues bit-identically, auto-resets included. The
  // thread count is not part of the state (results never depend on it). restore_state()
  // throws std::invalid_argument on a mismatch and leaves every env unchanged.
  std::vector<uint8_t> save_state() const;
  void restore_state(const uint8_t* data, std::size_t size);
  void restore_state(const std::vector<uint8_t>& b) { restore_state(b.data(), b.size()); }

 private:
  std::string task_;
  std::vector<std::unique_ptr<Env>> envs_;
  std::vector<uint64_t> episode_index_;
  uint64_t seed_ = 0;
  bool was_reset_ = false;
  int obs_dim_ = 0, action_dim_ = 0;
  ThreadPool pool_;
};

}  // namespace dia::models
