/*
 * dia.h — the stable C ABI of the dia diffusion-policy runtime.
 *
 * A controller loads a checkpoint (.dia, FlatBuffers) into an immutable dia_policy,
 * makes one dia_session per thread, and calls dia_policy_act() every control period.
 *
 * Thread rules
 *   - dia_policy is immutable after load: any number of threads may use one policy
 *     concurrently (create sessions, query info). Free it only after every session made
 *     from it has been freed.
 *   - dia_session holds scratch buffers and RNG state: one thread at a time per session.
 *
 * Real-time rules
 *   After dia_session_create() returns, the act calls (dia_policy_act, dia_policy_act_chain,
 *   dia_policy_act_batch, the anytime calls dia_policy_act_begin / _step / _end / _cancel,
 *   dia_session_reseed) perform no heap allocation, take no lock, throw nothing, make no
 *   system call, and run a fixed amount of work for a given policy and batch size (for
 *   dia_policy_act_step: per denoising step run).
 *   One exception, by request: a session made with threads > 1 (since 0.3) splits
 *   dia_policy_act_batch calls with n > 1 over worker threads started by
 *   dia_session_create. Such a call still allocates nothing and takes no lock; its only
 *   synchronisation is the split's own: atomic hand-off words that each side spins on
 *   briefly, then futex(2) FUTEX_WAIT / FUTEX_WAKE system calls when a side has to sleep
 *   (the workers between calls, the caller waiting for a preempted worker). Its wall time
 *   depends on the scheduling of those threads; the work done is still fixed.
 *
 * Errors
 *   Every call that can fail returns a dia_status. dia_last_error_message() returns a
 *   readable message for the calling thread's most recent failure (thread-local; valid until
 *   that thread's next dia call). Nothing aborts the host process, for any input.
 *
 * Finite outputs (what a controller may rely on)
 *   An act call that returns DIA_OK wrote only finite actions (and chain values). Loading
 *   refuses checkpoints whose stored floats exceed 1e15 in magnitude (docs/RELIABILITY.md),
 *   which keeps every realistic network far from float32 overflow; should a loaded network
 *   still overflow, the act call returns DIA_ERR_NON_FINITE instead of DIA_OK (a final
 *   finite scan of the outputs, no allocation, cost linear in the output size). A controller
 *   must treat any non-DIA_OK result as "no action this period" and never read the outputs.
 *
 * Units and shapes
 *   Observations and actions cross this boundary in raw (un-normalised) units; the policy
 *   applies the checkpoint's min-max scaling in both directions (SPEC section 1).
 *   Arrays are dense, row-major, float32, and every array is passed with its length in
 *   floats, which must equal the documented size exactly.
 *
 * Determinism
 *   The same checkpoint, seed, observations and call sequence give bit-identical actions,
 *   on any thread and from any language. The noise stream is Philox4x32-10; its layout is
 *   documented in docs/RNG.md. With bf16 weights (dia_session_params.weights, since 0.4)
 *   this holds within the mode and kernel path: the generic, avx2 and avx512 paths agree
 *   with each other, avx512bf16 computes its own bits (docs/RUNTIME.md section 10).
 */
#ifndef DIA_H_
#define DIA_H_

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(_WIN32)
#define DIA_API __declspec(dllexport)
#else
#define DIA_API __attribute__((visibility("default")))
#endif

/* Version of this header. Compare with dia_version() at run time: a library whose major
 * version differs from DIA_VERSION_MAJOR is not ABI compatible. A minor version adds
 * functions or appends struct fields (existing signatures never change): 0.2 added the
 * anytime act calls, 0.3 dia_session_params.threads, 0.4 dia_session_params.weights (bf16
 * weights) and the "avx512bf16" kernel path. */
#define DIA_VERSION_MAJOR 0
#define DIA_VERSION_MINOR 4
#define DIA_VERSION_PATCH 0
#define DIA_VERSION_ENCODE(maj, min, pat) (((maj) << 16) | ((min) << 8) | (pat))
#define DIA_VERSION DIA_VERSION_ENCODE(DIA_VERSION_MAJOR, DIA_VERSION_MINOR, DIA_VERSION_PATCH)

typedef enum dia_status {
  DIA_OK = 0,
  DIA_ERR_NULL_ARGUMENT = 1,  /* a required pointer was NULL */
  DIA_ERR_SIZE_MISMATCH = 2,  /* an array length or a param struct size is wrong */
  DIA_ERR_NON_FINITE = 3,     /* an observation holds NaN or Inf, or an output overflowed */
  DIA_ERR_IO = 4,             /* a file could not be opened or read */
  DIA_ERR_BAD_CHECKPOINT = 5, /* verification or semantic checks of a checkpoint failed */
  DIA_ERR_UNSUPPORTED = 6,    /* a valid checkpoint uses a feature this library lacks */
  DIA_ERR_OUT_OF_MEMORY = 7,  /* allocation failed (load or session creation only) */
  DIA_ERR_INVALID_ARGUMENT = 8, /* an argument outside its documented range */
  DIA_ERR_CALL_ORDER = 9,       /* a call out of its documented order (anytime act, dia_train.h) */
  DIA_ERR_TRAINER_FAILED = 10   /* training ABI: the trainer failed earlier and refuses further calls */
  /* Values are never renumbered; new codes are only appended. */
} dia_status;

typedef struct dia_policy dia_policy;   /* opaque, immutable, shared across threads */
typedef struct dia_session dia_session; /* opaque, one per thread */

/* Library version, encoded as DIA_VERSION_ENCODE(major, minor, patch). */
DIA_API uint32_t dia_version(void);
/* Library version as "major.minor.patch"; static storage. */
DIA_API const char* dia_version_string(void);
/* Readable name of a status code; static storage, never NULL. */
DIA_API const char* dia_status_string(dia_status status);
/* Message of the calling thread's most recent failed call ("" if none). Never NULL. */
DIA_API const char* dia_last_error_message(void);

/* ---- Policy ----------------------------------------------------------------------- */

/* Loads and verifies a checkpoint file. On success *out_policy owns a new policy. */
DIA_API dia_status dia_policy_load_file(const char* path, dia_policy** out_policy);
/* Loads from memory; the bytes are copied, so the caller may free them afterwards. Bytes
 * from an untrusted source are safe: they are verified before use. */
DIA_API dia_status dia_policy_load_buffer(const void* data, size_t size, dia_policy** out_policy);
/* Frees a policy (NULL is a no-op). */
DIA_API void dia_policy_free(dia_policy* policy);

/* The policy's checkpoint bytes (a .dia file's content, what dia_policy_load_buffer takes)
 * into buffer[capacity]; *out_size gets their size. Pass buffer NULL and capacity 0 to ask
 * for the size (DIA_ERR_SIZE_MISMATCH with *out_size set whenever capacity is too small).
 * Lets another library (libdia_train.so) or a program copy or store a loaded policy. */
DIA_API dia_status dia_policy_serialize(const dia_policy* policy, void* buffer, size_t capacity,
                                        size_t* out_size);

typedef struct dia_policy_info {
  size_t struct_size;          /* set to sizeof(dia_policy_info) before the call */
  uint32_t schema_version;     /* checkpoint schema version of the loaded file */
  int32_t obs_dim;             /* Do: raw observation width per history step */
  int32_t action_dim;          /* Da */
  int32_t horizon_steps;       /* Ta: chunk length returned by act */
  int32_t act_steps;           /* how many of the chunk a controller should execute */
  int32_t cond_steps;          /* To: observation history; act takes To*Do floats */
  int32_t denoising_steps;     /* K */
  int32_t ft_denoising_steps;  /* K_ft: steps run by the fine-tuned actor */
  const char* task_name;       /* owned by the policy; valid while it lives */
  const char* creator;         /* program that wrote the checkpoint, e.g. "dia <version> demo" */
} dia_policy_info;

/* Fills *info (info->struct_size must be set; older, smaller structs are filled up to
 * their size). */
DIA_API dia_status dia_policy_get_info(const dia_policy* policy, dia_policy_info* info);

/* Since 0.3. The kernel path the policy's sessions run: "avx512bf16" (since 0.4: AVX-512
 * with AVX512_BF16), "avx512", "avx2" or "generic" (a static string; NULL if policy is
 * NULL). Chosen when the policy is loaded: the best this CPU runs, or the one the
 * environment variable DIA_ISA names (avx512bf16|avx512|avx2|generic; for tests and
 * benchmarks). A DIA_ISA value that names no path makes the load fail with
 * DIA_ERR_INVALID_ARGUMENT, a path this CPU cannot run with DIA_ERR_UNSUPPORTED. With
 * float32 weights every path computes the same bits (docs/RUNTIME.md, "ISA dispatch"); with
 * bf16 weights (dia_session_params.weights) generic, avx2 and avx512 compute the same bits
 * and avx512bf16 its own (it rounds each layer's input to bf16 too; docs/RUNTIME.md, "bf16
 * weights"). */
DIA_API const char* dia_policy_isa(const dia_policy* policy);

/* ---- Session ---------------------------------------------------------------------- */

/* Extension rule: later versions only append fields, and a new field's zero value means
 * "the behaviour before it existed". dia_session_create accepts a larger struct_size (a
 * program built against a newer dia.h) when every byte beyond this struct is zero, and
 * returns DIA_ERR_UNSUPPORTED naming the byte otherwise. It also accepts the size of every
 * earlier version's struct (a program built against an older dia.h): 0.1 and 0.2 ended
 * after max_batch (struct_size == offsetof(dia_session_params, threads)); the fields such
 * a struct lacks take their defaults. Any other smaller size is DIA_ERR_SIZE_MISMATCH.
 * 0.4's `weights` took the 4 bytes of tail padding the 0.3 struct had, so the struct kept
 * its size (32 bytes on LP64 platforms) and dia_session_default_params() still fits a
 * 0.3 program's variable; that function has always zero-filled the whole struct, padding
 * included, so a 0.3 program that starts from it (as documented) passes weights = 0.
 * Known hazard: dia_session_default_params() returns the struct by value, so it writes
 * the whole current struct (32 bytes) into its caller's variable. A program built against
 * 0.1's or 0.2's dia.h (a 24-byte struct) must not call it with a 0.3 or later library:
 * rebuild it against this header, or fill its struct by hand (struct_size 24, then
 * seed, deterministic and max_batch), which dia_session_create accepts as above. The
 * struct's size is now frozen (a static assertion in bindings/c/dia_c.cpp): a field that
 * needs more room comes with a new, symbol-versioned defaults function, never by growing
 * this one's return value. */
typedef struct dia_session_params {
  size_t struct_size;     /* sizeof(dia_session_params); set by dia_session_default_params */
  uint64_t seed;          /* Philox key; default 0 */
  int32_t deterministic;  /* nonzero: evaluation sampling (no noise at t = 0, std floor 1e-3);
                             zero: exploring sampling as in fine-tuning rollouts (SPEC 3) */
  int32_t max_batch;      /* largest n for dia_policy_act_batch; scratch is sized for it;
                             default 1 */
  /* Since 0.3. Threads dia_policy_act_batch splits a batch's samples over, in
   * [0, DIA_MAX_SESSION_THREADS]; 0 (a zero-filled struct, the extension rule) means 1;
   * default 1; anything else is DIA_ERR_INVALID_ARGUMENT. dia_session_create starts
   * min(threads, max_batch) - 1 worker threads (each with its own scratch for its share of
   * max_batch samples; they inherit the creating thread's scheduling policy, priority
   * and affinity) and dia_session_free joins them. A call with n > 1 splits its
   * samples into contiguous ranges, one per thread, the calling thread running the first:
   * the actions and chains are bit-identical to threads = 1 (a sample's noise is keyed by
   * its call index, docs/RNG.md, and every sample is computed in the same order whatever
   * the batch), and the stream advances by n as before. dia_policy_act, _chain (n = 1),
   * the anytime calls, and n = 1 batches always run on the calling thread alone. See the
   * real-time rules above for what a split call does; docs/RUNTIME.md has the speed-up. */
  int32_t threads;
  /* Since 0.4 (in what was 0.3's tail padding). The format of the Linear weights this session's actors run with (a
   * dia_weights value; docs/RUNTIME.md "bf16 weights"): DIA_WEIGHTS_CHECKPOINT (0, a
   * zero-filled struct, the default) the checkpoint's own (float32, or bf16 for a file
   * written by `dia_convert --weights bf16`); DIA_WEIGHTS_FP32 float32 (a bf16 file's
   * weights widened exactly); DIA_WEIGHTS_BF16 bf16 (a float32 file's weights rounded to
   * nearest even; the first such session of a policy packs them, later ones share them).
   * Anything else is DIA_ERR_INVALID_ARGUMENT. Biases, LayerNorm, normalisation and every
   * activation and accumulator stay float32. Within a mode results are deterministic as
   * above; bf16 actions differ from float32 ones by the error docs/RUNTIME.md measures. */
  int32_t weights;
} dia_session_params;

typedef enum dia_weights {
  DIA_WEIGHTS_CHECKPOINT = 0,
  DIA_WEIGHTS_FP32 = 1,
  DIA_WEIGHTS_BF16 = 2
} dia_weights;

/* Largest dia_session_params.threads (a fixed cap, the same on every machine). */
#define DIA_MAX_SESSION_THREADS 256

/* Defaults: seed 0, deterministic 1, max_batch 1, threads 1, weights DIA_WEIGHTS_CHECKPOINT. */
DIA_API dia_session_params dia_session_default_params(void);

/* Makes a session for a policy. All memory the act calls need is allocated here. */
DIA_API dia_status dia_session_create(const dia_policy* policy, const dia_session_params* params,
                                      dia_session** out_session);
/* Frees a session (NULL is a no-op). */
DIA_API void dia_session_free(dia_session* session);
/* Restarts the noise stream at `seed` (the call counter returns to 0). */
DIA_API dia_status dia_session_reseed(dia_session* session, uint64_t seed);

/* ---- Acting ----------------------------------------------------------------------- */

/* One chain: raw observation history obs[cond_steps * obs_dim] (oldest first) in, raw
 * action chunk actions[horizon_steps * action_dim] (row = time step) out. Non-finite
 * observations are rejected with DIA_ERR_NON_FINITE and the session's stream is left
 * unchanged (outputs untouched). Stream position after errors: an argument error
 * (NULL, size, n, non-finite obs) leaves the noise stream where it was; DIA_ERR_NON_FINITE
 * for an overflowed OUTPUT (finite obs) means the call ran and consumed its noise: the
 * stream has advanced exactly as after DIA_OK (by n for a batch), so the k-th call that
 * passed the argument checks always draws noise k, and the outputs hold unspecified values.
 * The same holds for dia_policy_act_chain and dia_policy_act_batch. */
DIA_API dia_status dia_policy_act(dia_session* session, const float* obs, size_t obs_len,
                                  float* actions, size_t actions_len);

/* As dia_policy_act, and also writes the chain that fine-tuning and value probes need:
 * chain[(ft_denoising_steps + 1) * horizon_steps * action_dim], normalised units; entry 0
 * is the input of the first fine-tuned step, entry j+1 the output of fine-tuned step j
 * (sampling order), so the last entry is the normalised action before
 * final_action_clip_value. */
DIA_API dia_status dia_policy_act_chain(dia_session* session, const float* obs, size_t obs_len,
                                        float* actions, size_t actions_len, float* chain,
                                        size_t chain_len);

/* n chains at once (1 <= n <= max_batch): obs[n * cond_steps * obs_dim],
 * actions[n * horizon_steps * action_dim], chain NULL or
 * chain[n * (ft_denoising_steps + 1) * horizon_steps * action_dim], sample-major. Sample i
 * of a batch consumes the noise that the i-th of n consecutive dia_policy_act calls would. */
DIA_API dia_status dia_policy_act_batch(dia_session* session, size_t n, const float* obs,
                                        size_t obs_len, float* actions, size_t actions_len,
                                        float* chain, size_t chain_len);

/* ---- Anytime act (since 0.2) --------------------------------------------------------- */

/* One dia_policy_act cut into bounded pieces, for a fixed-rate loop that cannot wait for a
 * whole chain in one period (examples/anytime_controller, docs/RUNTIME.md):
 *
 *   dia_policy_act_begin(s, obs, obs_len);            -- observation terms, initial latent
 *   do dia_policy_act_step(s, steps_this_tick, &done); while (!done);   -- over ticks
 *   dia_policy_act_end(s, actions, actions_len, NULL, 0);
 *
 * The actions (and chain) are bit-identical to what dia_policy_act (dia_policy_act_chain)
 * would have returned in place of dia_policy_act_begin, for every way of splitting the K
 * steps. dia_policy_act_begin takes the session's next call index, as dia_policy_act does
 * (the stream advances by one there); the chain keeps its seed and index even if
 * dia_session_reseed runs before its end.
 *
 * Call order: begin, then step until *done is nonzero, then end. DIA_ERR_CALL_ORDER, with
 * the session and any chain in progress left exactly as they were, for: begin while a
 * chain is in progress, step or end without one, end before done, and dia_policy_act /
 * _chain / _batch while a chain is in progress (they share its buffers). Argument errors
 * (NULL, sizes, NaN/Inf in obs) change nothing either; dia_policy_act_begin's leave the
 * stream where it was. A DIA_ERR_NON_FINITE from dia_policy_act_end (overflowed outputs)
 * ends the chain as DIA_OK would. Time: dia_policy_act_begin costs the observation terms
 * (the first layer's observation columns per actor, and DPPO's cond_mlp if the checkpoint
 * has one), each step one network evaluation, dia_policy_act_end O(Ta * Da); bench/runtime
 * prints the worst case of each so a loop can size its per-tick budget. */

/* Starts a chain on the raw observation history obs[cond_steps * obs_dim]. */
DIA_API dia_status dia_policy_act_begin(dia_session* session, const float* obs, size_t obs_len);
/* Runs min(max_steps, steps left) denoising steps of the chain in progress (max_steps >= 0,
 * else DIA_ERR_INVALID_ARGUMENT) and sets *done to 1 when all K steps have run, else 0. */
DIA_API dia_status dia_policy_act_step(dia_session* session, int32_t max_steps, int32_t* done);
/* Finishes a done chain: actions[horizon_steps * action_dim] raw, and if chain is not NULL
 * chain[(ft_denoising_steps + 1) * horizon_steps * action_dim] as dia_policy_act_chain
 * (chain_len is ignored when chain is NULL). */
DIA_API dia_status dia_policy_act_end(dia_session* session, float* actions, size_t actions_len,
                                      float* chain, size_t chain_len);
/* Drops the chain in progress, if any (its call index stays used); always DIA_OK for a
 * non-NULL session. */
DIA_API dia_status dia_policy_act_cancel(dia_session* session);

#ifdef __cplusplus
}
#endif
#endif /* DIA_H_ */
