// The C++ inference API of dia: an immutable Policy built from a PolicyModel, and a
// per-thread Session that runs the DDPM sampler (SPEC 2, 3). The C ABI (include/dia.h,
// bindings/c) is a thin wrapper over these classes, and the trainer uses them directly for
// its fine-tuning rollouts, so there is exactly one sampler in the project.
//
// Real-time contract (ARCHITECTURE.md): every Session method except the constructor
// performs no heap allocation, takes no lock, throws nothing, makes no system call and runs
// a fixed amount of work for a given policy and n. Bad arguments give a Status and a
// static message and leave the session unchanged.
//
// Determinism: a sample's result depends only on (policy, seed, call counter, obs), never
// on n, the thread or the other samples of a batch: the kernels reduce every output
// element in the same fixed order whatever the batch size (docs/RUNTIME.md), and the noise
// stream is counter-based (docs/RNG.md).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "runtime/ddpm.h"
#include "runtime/kernel_set.h"
#include "runtime/model.h"
#include "runtime/status.h"

namespace dia {

// Status (runtime/status.h) is dia_status as a C++ enum. kMaxBatch bounds
// SessionOptions::max_batch, here and in the C ABI (dia_session_params.max_batch).
constexpr int kMaxBatch = 65536;

// Which copy of the actor evaluates a step: SPEC 3, steps with t < K_ft use the fine-tuned
// actor, the others the pre-trained one.
enum class ActorId : int { kPretrained = 0, kFinetuned = 1 };

namespace detail {
struct PolicyImpl;
struct SessionImpl;
}  // namespace detail

class Policy {
 public:
  // Validates `model` (dia::checkpoint::validate plus the runtime's own limits), prepacks
  // the weights, precomputes the time embeddings of every t for both actors and the step
  // coefficients. Returns nullptr with a message in *error (may be NULL) on failure; never
  // throws (std::bad_alloc is reported as an error too, see create_status).
  static std::unique_ptr<Policy> create(PolicyModel model, std::string* error);
  // As create(), also giving the status (kBadCheckpoint, kUnsupported, kOutOfMemory).
  // The kernel path is the one runtime/isa.h's isa_from_environment() picks (DIA_ISA, else
  // the best this CPU runs); a DIA_ISA value that names no path is kInvalidArgument, one
  // this CPU cannot run kUnsupported, both with a message.
  static std::unique_ptr<Policy> create(PolicyModel model, std::string* error, Status* status);
  // As create() on a given kernel path (DIA_ISA is not read); kUnsupported if this CPU
  // cannot run it. Every path gives the same bits; this is for tests and benchmarks.
  static std::unique_ptr<Policy> create(PolicyModel model, std::string* error, Status* status,
                                        kernels::Isa isa);
  ~Policy();
  Policy(const Policy&) = delete;
  Policy& operator=(const Policy&) = delete;

  const PolicyModel& model() const;
  kernels::Isa isa() const;  // the kernel path its sessions run (runtime/isa.h)
  // Whether the checkpoint stores the actors' weights as bf16 (schema version 3).
  bool stored_bf16() const;
  const StepCoefficients& coefficients() const;

  int obs_dim() const;             // Do
  int action_dim() const;          // Da
  int horizon_steps() const;       // Ta
  int act_steps() const;
  int cond_steps() const;          // To
  int denoising_steps() const;     // K
  int ft_denoising_steps() const;  // K_ft
  int obs_size() const;            // To*Do: floats of one observation history
  int action_size() const;         // Ta*Da: floats of one action chunk
  int chain_size() const;          // (K_ft+1)*Ta*Da: floats of one recorded chain

  // The actor that runs DDPM time index t (SPEC 3).
  ActorId actor_for_t(int t) const { return t < ft_denoising_steps() ? ActorId::kFinetuned : ActorId::kPretrained; }

  // Normalisation (SPEC 1), n samples of contiguous rows each. x_n = 2(x-min)/(max-min)-1
  // per dimension, 0 where max == min; observations are then clipped to [-10, 10]. A
  // model with normalization.obs_scaling = kDppoEpsilon (an imported DPPO checkpoint) maps
  // observations as DPPO's wrappers do instead: 2((x-min)/(max-min+1e-6)-0.5), no clip.
  // unnormalize_action is the exact inverse map x = (x_n+1)/2 (max-min) + min (no clip).
  // Allocation-free; the pointers must not be NULL.
  void normalize_obs(size_t n, const float* obs_raw, float* obs_normalized) const;
  void normalize_action(size_t n, const float* action_raw, float* action_normalized) const;
  void unnormalize_action(size_t n, const float* action_normalized, float* action_raw) const;

  const detail::PolicyImpl& impl() const { return *impl_; }

 private:
  Policy();
  std::unique_ptr<detail::PolicyImpl> impl_;
};

// Largest SessionOptions::threads (and dia_session_params.threads): a fixed cap rather than
// one derived from the machine, so that a value valid on one machine is valid on all.
constexpr int kMaxSessionThreads = 256;

// The Linear weights a session's actors run with (issue 13 item 3, docs/RUNTIME.md "bf16
// weights"). kCheckpoint (the default, 0 in the C ABI): the format the checkpoint stores.
// kFp32: float32 (a bf16 checkpoint's weights widened, exactly). kBf16: bf16 (a float32
// checkpoint's weights rounded to nearest even when the first such session is made).
// Biases, LayerNorm, normalisation, the time embedding and all activations stay float32.
enum class WeightFormat : int { kCheckpoint = 0, kFp32 = 1, kBf16 = 2 };

struct SessionOptions {
  uint64_t seed = 0;          // Philox key (docs/RNG.md)
  bool deterministic = true;  // true: evaluation sampling; false: exploring (SPEC 3)
  int max_batch = 1;          // largest n any method of the session accepts (>= 1)
  // Threads act_batch / act_batch_normalized split a batch's samples over (1 ..
  // kMaxSessionThreads; issue 13 item 2, docs/RUNTIME.md "Batch split"). The session starts
  // min(threads, max_batch) - 1 worker threads in its constructor and joins them in its
  // destructor; results are bit-identical to threads = 1. Single-sample calls (n = 1), the
  // anytime act, predict_noise and denoise_step always run on the calling thread.
  int threads = 1;
  WeightFormat weights = WeightFormat::kCheckpoint;
};

class Session {
 public:
  // Allocates every buffer the methods below need (sized for options.max_batch) and starts
  // the batch split's worker threads (options.threads). Throws std::bad_alloc if memory
  // runs out, std::system_error if the system refuses a thread, and std::invalid_argument
  // if max_batch < 1 or is absurdly large or threads is outside [1, kMaxSessionThreads];
  // the C ABI turns all three into statuses. `policy` must outlive the session. The first
  // session of a policy in a weight format the policy has not packed yet packs it
  // (options.weights; thread-safe, once per policy and format).
  Session(const Policy& policy, const SessionOptions& options);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  const Policy& policy() const;
  const SessionOptions& options() const;
  bool weights_bf16() const;  // whether this session's actors run bf16 weights

  // n chains (1 <= n <= max_batch). obs_raw[n * obs_size] raw units, actions_raw[n *
  // action_size] raw units out, chain NULL or chain[n * chain_size] normalised (entry 0 =
  // input of the first fine-tuned step, entry j+1 = output of fine-tuned step j, before
  // final_action_clip_value), all sample-major. Sample i consumes the noise of call
  // counter()+i; on success counter() advances by n. Errors (kNullArgument,
  // kInvalidArgument for n out of range, kNonFinite for NaN/Inf in obs) leave the counter
  // unchanged and the outputs untouched; *message (may be NULL) gets a static string.
  // kNonFinite is also returned when an output (action or chain) is NaN or Inf although
  // obs was finite (the network overflowed float32): then the counter HAS advanced by n
  // and the outputs hold unspecified values. With options().threads > 1 and n > 1 the
  // samples are split into contiguous ranges run concurrently on the session's worker
  // threads, each range on its own scratch; the call returns when all are done (the only
  // synchronisation is the split's own: atomics, and futex sleep/wake system calls when a
  // side has to wait; runtime/batch_split.h).
  Status act_batch(size_t n, const float* obs_raw, float* actions_raw, float* chain,
                   const char** message = nullptr);
  // n = 1 convenience.
  Status act(const float* obs_raw, float* actions_raw, float* chain = nullptr,
             const char** message = nullptr) {
    return act_batch(1, obs_raw, actions_raw, chain, message);
  }
  // As act_batch but in normalised units on both sides, for a trainer that already keeps
  // normalised observations: obs_normalized is used as given (not clipped), and
  // actions_normalized is the final latent after final_action_clip_value. Split over
  // threads as act_batch.
  Status act_batch_normalized(size_t n, const float* obs_normalized, float* actions_normalized,
                              float* chain, const char** message = nullptr);

  // ---- Anytime act (one chain, n = 1, cut into bounded pieces of work) ------------------
  // act_begin normalises obs_raw[obs_size], computes the chain's observation terms and its
  // initial latent, and takes call index counter() (the counter advances by 1 now; the
  // chain keeps that seed and index even if reseed() or set_counter() run before its end).
  // act_step runs min(max_steps, steps left) denoising steps (max_steps >= 0) and sets
  // *done when all K have run; act_end writes actions_raw[action_size] and, if chain is
  // not NULL, chain[chain_size], exactly as act() would have for the same seed and counter
  // (bit-identical for every split). act_cancel drops a chain in progress (its call index
  // stays used). Order errors are kCallOrder and change nothing: act_begin while a chain
  // is in progress, act_step/act_end without one, act_end before done. While a chain is in
  // progress the other act methods, predict_noise and denoise_step return kCallOrder too
  // (they share its buffers). Otherwise errors as act_batch: kNullArgument, kNonFinite for
  // NaN/Inf in obs (act_begin, counter unchanged) or in the outputs (act_end, the chain is
  // over). Same real-time contract as act_batch; the cost of act_begin is that of the
  // observation terms (one matrix-vector product per actor, plus the cond_mlp if any),
  // each act_step is one network evaluation, act_end is O(action_size).
  Status act_begin(const float* obs_raw, const char** message = nullptr);
  Status act_step(int max_steps, bool* done, const char** message = nullptr);
  Status act_end(float* actions_raw, float* chain, const char** message = nullptr);
  void act_cancel();
  bool act_in_progress() const;
  int act_steps_done() const;  // steps run of the chain in progress (0 if none)

  // Restarts the noise stream at `seed`; the counter returns to 0.
  void reseed(uint64_t seed);
  uint64_t seed() const;
  // The index of the next act call's noise (docs/RNG.md). A trainer saves counter() and
  // restores it with set_counter() to resume the stream exactly.
  uint64_t counter() const;
  void set_counter(uint64_t counter);

  // ---- Direct network access (tests, trainer parity checks) --------------------------
  // eps = actor(x_t, t, obs) for n samples (1 <= n <= max_batch, 0 <= t < K).
  // x_normalized[n * action_size], obs_normalized[n * obs_size], eps_out[n * action_size].
  Status predict_noise(ActorId actor, size_t n, const float* x_normalized, int t,
                       const float* obs_normalized, float* eps_out,
                       const char** message = nullptr);
  // One DDPM step from x_t at time t with the given standard-normal noise
  // noise[n * action_size] (clipped here to +-randn_clip_value, as the sampler does):
  // eps = actor(...), x0 = clip(x0_from_xt x_t - x0_from_eps eps, +-denoised_clip_value),
  // mu = mu_from_x0 x0 + mu_from_xt x_t, x_next = mu + s z. s is the exploring
  // (max(std_t, min_sampling_denoising_std)) or deterministic (0 at t = 0, else
  // max(std_t, 1e-3)) scale. mu_out[n * action_size] and std_out[1] (s) may be NULL.
  // Does not touch the counter. The actor is the given one, not actor_for_t(t).
  Status denoise_step(ActorId actor, size_t n, const float* x_t, int t,
                      const float* obs_normalized, const float* noise, float* x_next,
                      float* mu_out, float* std_out, bool exploring,
                      const char** message = nullptr);

  // The scale s of step t in this session's mode (see denoise_step).
  float sampling_std(int t) const;

 private:
  Status check_outputs(size_t n, const float* actions, const float* chain,
                       const char** message) const;
  std::unique_ptr<detail::SessionImpl> impl_;
};

// The noise of the runtime's stream (docs/RNG.md), exposed so that tests and other tools
// can reproduce a chain: the `count` standard normals (count <= action_size) of draw
// `draw` (0 = initial latent, 1 + (K-1-t) = the z of the step at time t) of call
// `call` with key `seed`, before clipping.
void runtime_noise(uint64_t seed, uint64_t call, uint32_t draw, size_t count, float* out);

}  // namespace dia
