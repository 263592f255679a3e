#include "trainer/finetune/ppo_math.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace dia::finetune {

void shuffle_indices(std::vector<int>& v, PhiloxStream& rng) {
  for (int i = static_cast<int>(v.size()) - 1; i > 0; --i)
    std::swap(v[i], v[rng.below(static_cast<uint32_t>(i + 1))]);
}

std::vector<float> denoising_discount(int k_ft, double gamma_denoising) {
  std::vector<float> d(k_ft);
  for (int j = 0; j < k_ft; ++j) d[j] = static_cast<float>(std::pow(gamma_denoising, k_ft - 1 - j));
  return d;
}

std::vector<float> clip_coefficients(int k_ft, double clip_base, double clip_max, double rate) {
  std::vector<float> c(k_ft);
  if (k_ft == 1) {
    c[0] = static_cast<float>(clip_max);
    return c;
  }
  for (int j = 0; j < k_ft; ++j) {
    const double tau = static_cast<double>(j) / (k_ft - 1);
    const double shape =
        std::abs(rate) < 1e-12 ? tau : (std::exp(rate * tau) - 1.0) / (std::exp(rate) - 1.0);
    c[j] = static_cast<float>(clip_base + (clip_max - clip_base) * shape);
  }
  return c;
}

void normalize_advantages(std::vector<float>& a) {
  if (a.empty()) return;
  double mean = 0;
  for (float v : a) mean += v;
  mean /= static_cast<double>(a.size());
  double ss = 0;
  for (float v : a) ss += (v - mean) * (v - mean);
  const double sd = std::sqrt(ss / static_cast<double>(a.size()));
  for (float& v : a) v = static_cast<float>((v - mean) / (sd + 1e-8));
}

void apply_denoising_discount(std::vector<float>& a, const std::vector<float>& disc) {
  const size_t k = disc.size();
  if (k == 0 || a.size() % k) throw std::invalid_argument("apply_denoising_discount: size");
  for (size_t i = 0; i < a.size(); ++i) a[i] *= disc[i % k];
}

void apply_denoising_discount(std::vector<float>& a, const std::vector<float>& disc, const std::vector<int>& steps) {
  if (steps.size() != a.size()) throw std::invalid_argument("apply_denoising_discount: size");
  for (size_t i = 0; i < a.size(); ++i) a[i] *= disc.at(static_cast<size_t>(steps[i]));
}

namespace {
// The loss of SPEC 5.4 with entry i's step j given by step(i).
template <class StepOf>
PolicyLossStats policy_loss(const std::vector<float>& adv, const std::vector<float>& new_logprob,
                            const std::vector<float>& old_logprob, const std::vector<float>& clip, StepOf step,
                            std::vector<float>* grad_new_logprob) {
  const size_t n = adv.size();
  if (grad_new_logprob) grad_new_logprob->assign(n, 0.0f);
  PolicyLossStats s;
  const double inv_n = 1.0 / static_cast<double>(n);
  for (size_t i = 0; i < n; ++i) {
    const double eps = clip[step(i)];
    const double logratio = static_cast<double>(new_logprob[i]) - old_logprob[i];
    const double r = std::exp(logratio);
    const double a = adv[i];
    const double l1 = -a * r;
    const double l2 = -a * std::clamp(r, 1.0 - eps, 1.0 + eps);
    s.loss += std::max(l1, l2);
    s.approx_kl += (r - 1.0) - logratio;
    s.clipfrac += std::abs(r - 1.0) > eps ? 1.0 : 0.0;
    s.ratio_mean += r;
    // d/dnew of -A r is -A r; the clipped term is constant in new outside [1-eps, 1+eps].
    const bool inside = r >= 1.0 - eps && r <= 1.0 + eps;
    if (grad_new_logprob && (l1 >= l2 || inside))
      (*grad_new_logprob)[i] = static_cast<float>(-a * r * inv_n);
  }
  s.loss *= inv_n;
  s.approx_kl *= inv_n;
  s.clipfrac *= inv_n;
  s.ratio_mean *= inv_n;
  return s;
}
}  // namespace

PolicyLossStats clipped_policy_loss(const std::vector<float>& adv,
                                    const std::vector<float>& new_logprob,
                                    const std::vector<float>& old_logprob,
                                    const std::vector<float>& clip, int k_ft,
                                    std::vector<float>* grad_new_logprob) {
  const size_t n = adv.size();
  if (new_logprob.size() != n || old_logprob.size() != n || clip.size() != static_cast<size_t>(k_ft) ||
      n % k_ft)
    throw std::invalid_argument("clipped_policy_loss: sizes");
  const size_t k = static_cast<size_t>(k_ft);
  return policy_loss(adv, new_logprob, old_logprob, clip, [k](size_t i) { return i % k; }, grad_new_logprob);
}

PolicyLossStats clipped_policy_loss(const std::vector<float>& adv, const std::vector<float>& new_logprob,
                                    const std::vector<float>& old_logprob, const std::vector<float>& clip,
                                    const std::vector<int>& steps, std::vector<float>* grad_new_logprob) {
  const size_t n = adv.size();
  if (new_logprob.size() != n || old_logprob.size() != n || steps.size() != n)
    throw std::invalid_argument("clipped_policy_loss: sizes");
  for (int j : steps)
    if (j < 0 || static_cast<size_t>(j) >= clip.size()) throw std::invalid_argument("clipped_policy_loss: step");
  return policy_loss(adv, new_logprob, old_logprob, clip, [&steps](size_t i) { return static_cast<size_t>(steps[i]); },
                     grad_new_logprob);
}

double explained_variance(const std::vector<float>& pred, const std::vector<float>& y) {
  if (pred.size() != y.size() || y.empty()) return std::numeric_limits<double>::quiet_NaN();
  // Two passes over the data in double, no copies (the update stage allocates nothing).
  const double n = static_cast<double>(y.size());
  double my = 0, mr = 0;
  for (size_t i = 0; i < y.size(); ++i) {
    my += y[i];
    mr += static_cast<double>(y[i]) - pred[i];
  }
  my /= n;
  mr /= n;
  double vy = 0, vr = 0;
  for (size_t i = 0; i < y.size(); ++i) {
    const double dy = y[i] - my, dr = (static_cast<double>(y[i]) - pred[i]) - mr;
    vy += dy * dy;
    vr += dr * dr;
  }
  if (vy == 0) return std::numeric_limits<double>::quiet_NaN();
  return 1.0 - (vr / n) / (vy / n);
}

}  // namespace dia::finetune
