#include "trainer/finetune/ppo_update.h"

#include "trainer/finetune/logprob.h"

namespace dia::finetune {

std::vector<float> actor_logprobs(nn::DiffusionMlp<float>& actor, const LogprobSpec& spec, const StepBatch& b,
                                  nn::Mat<float>* grad_mu, nn::DdpmMeanCache<float>* cache) {
  const nn::Mat<float>& eps = actor.forward(b.X, b.t, b.OBS);
  const nn::Mat<float> mu = nn::ddpm_mean<float>(*spec.coef, b.X, eps, b.t, spec.denoised_clip_value, cache);
  const int cols = static_cast<int>(b.X.cols()), A = static_cast<int>(b.X.rows());
  std::vector<float> lp(cols);
  if (grad_mu) grad_mu->resize(A, cols);
  for (int c = 0; c < cols; ++c) {
    const float s = logprob_std(spec.coef->std[b.t[c]], spec.min_logprob_denoising_std);
    lp[c] = denoising_logprob(b.XN.col(c).data(), mu.col(c).data(), s, spec.horizon_steps, spec.action_dim,
                              spec.act_steps, grad_mu ? grad_mu->col(c).data() : nullptr);
  }
  return lp;
}

PolicyLossStats actor_policy_loss(nn::DiffusionMlp<float>& actor, const LogprobSpec& spec, const StepBatch& b,
                                  const std::vector<float>& adv, const std::vector<float>& old_logprob,
                                  const std::vector<float>& clip, int k_ft, bool backward) {
  nn::Mat<float> grad_mu;
  nn::DdpmMeanCache<float> cache;
  const auto new_lp = actor_logprobs(actor, spec, b, backward ? &grad_mu : nullptr, backward ? &cache : nullptr);
  std::vector<float> g;
  const auto st = clipped_policy_loss(adv, new_lp, old_logprob, clip, k_ft, backward ? &g : nullptr);
  if (backward) {
    // chain rule: dL/dmu = dL/dlogprob * dlogprob/dmu, then through the mean to eps.
    for (Eigen::Index c = 0; c < grad_mu.cols(); ++c) grad_mu.col(c) *= g[c];
    const nn::Mat<float> deps = nn::ddpm_mean_backward<float>(*spec.coef, cache, grad_mu);
    actor.zero_grad();
    actor.backward(deps);
  }
  return st;
}

}  // namespace dia::finetune
