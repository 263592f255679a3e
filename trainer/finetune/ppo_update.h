// The actor's side of one PPO minibatch step (SPEC 4, 5): log-probabilities of the
// fine-tuned actor at recorded (x_k, t, obs) columns through the DDPM-mean helper, the
// clipped policy loss, and its backward into the actor's gradient buffers. A free function
// so a finite-difference test can check the whole composition (tests/finetune), and
// ChunkedActor, the same computation split over fixed column chunks on the trainer's
// thread pool (issue 10), which the training loop uses.
#pragma once

#include <vector>

#include "runtime/ddpm.h"
#include "trainer/finetune/chunk_pool.h"
#include "trainer/finetune/ppo_math.h"
#include "trainer/nn/ddpm_mean.h"
#include "trainer/nn/networks.h"
#include "trainer/nn/replicas.h"

namespace dia::finetune {

// Columns of (decision, fine-tuned step) samples: input latent x_k, output latent x_{k+1},
// observation and DDPM time t = K_ft - 1 - k, in (decision, k) order.
struct StepBatch {
  nn::Mat<float> X, XN, OBS;
  std::vector<int> t;
};

struct LogprobSpec {
  const StepCoefficients* coef = nullptr;
  float denoised_clip_value = 1.0f;
  float min_logprob_denoising_std = 0.1f;
  int horizon_steps = 0, action_dim = 0, act_steps = 0;
};

// SPEC 4 per column; with grad_mu/cache, also d(logprob)/d(mu) and the mean's cache.
std::vector<float> actor_logprobs(nn::DiffusionMlp<float>& actor, const LogprobSpec& spec, const StepBatch& b,
                                  nn::Mat<float>* grad_mu = nullptr, nn::DdpmMeanCache<float>* cache = nullptr);

// SPEC 5.3-5.5 on the batch with advantages adv (already normalised and discounted) and
// old log-probs. With backward, zeroes the actor's gradients and accumulates
// d(policy loss)/d(actor parameters).
PolicyLossStats actor_policy_loss(nn::DiffusionMlp<float>& actor, const LogprobSpec& spec, const StepBatch& b,
                                  const std::vector<float>& adv, const std::vector<float>& old_logprob,
                                  const std::vector<float>& clip, int k_ft, bool backward);

// One chunk's columns and the workspace of its forward and backward, kept across
// minibatches so that, at a fixed chunk width, nothing is allocated after the first.
struct ActorChunk {
  StepBatch b;
  nn::Mat<float> mu, grad_mu, deps;
  nn::DdpmMeanCache<float> cache;
  std::vector<float> lp;
};

// actor_logprobs and the policy-gradient backward over a batch split into n_chunks fixed
// chunks (the trainer passes nn::chunks_for of its minibatch), chunk c through replica c of
// the actor (trainer/nn/replicas.h). The caller fills the chunks (contiguous ranges of its
// decisions, so the concatenation in chunk order is the batch's (decision, k) order); the
// results are the same bits for any thread count.
// Holds pointers into the actor: build it after the actor has its final place.
class ChunkedActor {
 public:
  explicit ChunkedActor(nn::DiffusionMlp<float>& actor, int n_chunks = nn::kChunks)
      : replicas_(actor, n_chunks), chunks_(static_cast<size_t>(n_chunks)) {}
  int n_chunks() const { return replicas_.size(); }

  // fill(c, StepBatch&) writes chunk c's columns (it runs on a worker thread and may be
  // called for several chunks at once); then every chunk's log-probs (and, with grad,
  // d logprob/d mu) are computed with the actor's current weights.
  template <class Fill>
  void logprobs(ChunkPool& pool, const LogprobSpec& spec, Fill& fill, bool grad) {
    replicas_.sync_weights();
    auto task = [&](int c) {
      ActorChunk& ch = chunks_[static_cast<size_t>(c)];
      fill(c, ch.b);
      chunk_logprobs(c, spec, grad);
    };
    pool.run(n_chunks(), task);
    gather_logprobs();
  }
  // Every chunk's log-probs in chunk order (the layout of the caller's batch).
  const std::vector<float>& new_logprobs() const { return lp_; }
  // g = dL/d(logprob) in the layout of new_logprobs(): zeroes the actor's gradient and
  // accumulates dL/d(actor parameters), the chunks' partial sums added in chunk order.
  // Uses the caches of the last logprobs(..., grad = true).
  void backward(ChunkPool& pool, const LogprobSpec& spec, const std::vector<float>& g);

 private:
  void chunk_logprobs(int c, const LogprobSpec& spec, bool grad);
  void gather_logprobs();

  nn::Replicas<nn::DiffusionMlp<float>> replicas_;
  std::vector<ActorChunk> chunks_;
  std::vector<int> offset_;  // first column of each chunk in new_logprobs()
  std::vector<float> lp_;
};

}  // namespace dia::finetune
