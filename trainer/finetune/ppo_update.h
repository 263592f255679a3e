// The actor's side of one PPO minibatch step (SPEC 4, 5): log-probabilities of the
// fine-tuned actor at recorded (x_k, t, obs) columns through the DDPM-mean helper, the
// clipped policy loss, and its backward into the actor's gradient buffers. A free function
// so a finite-difference test can check the whole composition (tests/finetune).
#pragma once

#include <vector>

#include "runtime/ddpm.h"
#include "trainer/finetune/ppo_math.h"
#include "trainer/nn/ddpm_mean.h"
#include "trainer/nn/networks.h"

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

}  // namespace dia::finetune
