#include "trainer/finetune/ppo_update.h"

#include <stdexcept>

#include "trainer/finetune/logprob.h"

namespace dia::finetune {

namespace {
// SPEC 4 on the columns of b into lp (and grad_mu/cache when given), every buffer reused.
void logprobs_into(nn::DiffusionMlp<float>& actor, const LogprobSpec& spec, const StepBatch& b, nn::Mat<float>& mu,
                   std::vector<float>& lp, nn::Mat<float>* grad_mu, nn::DdpmMeanCache<float>* cache) {
  const nn::Mat<float>& eps = actor.forward(b.X, b.t, b.OBS);
  nn::ddpm_mean_into<float>(*spec.coef, b.X, eps, b.t, spec.denoised_clip_value, mu, cache);
  const int cols = static_cast<int>(b.X.cols()), A = static_cast<int>(b.X.rows());
  lp.resize(static_cast<size_t>(cols));
  if (grad_mu) grad_mu->resize(A, cols);
  for (int c = 0; c < cols; ++c) {
    const float s = logprob_std(spec.coef->std[b.t[c]], spec.min_logprob_denoising_std);
    lp[c] = denoising_logprob(b.XN.col(c).data(), mu.col(c).data(), s, spec.horizon_steps, spec.action_dim,
                              spec.act_steps, grad_mu ? grad_mu->col(c).data() : nullptr);
  }
}
}  // namespace

std::vector<float> actor_logprobs(nn::DiffusionMlp<float>& actor, const LogprobSpec& spec, const StepBatch& b,
                                  nn::Mat<float>* grad_mu, nn::DdpmMeanCache<float>* cache) {
  nn::Mat<float> mu;
  std::vector<float> lp;
  logprobs_into(actor, spec, b, mu, lp, grad_mu, cache);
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

void ChunkedActor::chunk_logprobs(int c, const LogprobSpec& spec, bool grad) {
  ActorChunk& ch = chunks_[static_cast<size_t>(c)];
  if (ch.b.X.cols() == 0) {  // a batch narrower than kChunks decisions leaves chunks empty
    ch.lp.clear();
    return;
  }
  logprobs_into(replicas_[c], spec, ch.b, ch.mu, ch.lp, grad ? &ch.grad_mu : nullptr, grad ? &ch.cache : nullptr);
}

void ChunkedActor::gather_logprobs() {
  offset_.resize(chunks_.size());
  size_t n = 0;
  for (size_t c = 0; c < chunks_.size(); ++c) {
    offset_[c] = static_cast<int>(n);
    n += chunks_[c].lp.size();
  }
  lp_.resize(n);
  for (size_t c = 0; c < chunks_.size(); ++c)
    std::copy(chunks_[c].lp.begin(), chunks_[c].lp.end(), lp_.begin() + offset_[c]);
}

void ChunkedActor::backward(ChunkPool& pool, const LogprobSpec& spec, const std::vector<float>& g) {
  if (g.size() != lp_.size()) throw std::invalid_argument("ChunkedActor::backward: gradient size");
  auto task = [&](int c) {
    ActorChunk& ch = chunks_[static_cast<size_t>(c)];
    nn::DiffusionMlp<float>& net = replicas_[c];
    net.zero_grad();
    if (ch.b.X.cols() == 0) return;
    // chain rule: dL/dmu = dL/dlogprob * dlogprob/dmu, then through the mean to eps.
    const float* gc = g.data() + offset_[static_cast<size_t>(c)];
    for (Eigen::Index j = 0; j < ch.grad_mu.cols(); ++j) ch.grad_mu.col(j) *= gc[j];
    nn::ddpm_mean_backward_into<float>(*spec.coef, ch.cache, ch.grad_mu, ch.deps);
    net.backward(ch.deps);
  };
  pool.run(n_chunks(), task);
  replicas_.reduce_grads();
}

}  // namespace dia::finetune
