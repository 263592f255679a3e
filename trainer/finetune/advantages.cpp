#include "trainer/finetune/advantages.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace dia::finetune {

OuterGaeResult outer_gae(const OuterGaeInput& in, double gamma, double gae_lambda,
                         TruncationMode mode) {
  OuterGaeResult out;
  outer_gae_into(in, gamma, gae_lambda, mode, out);
  return out;
}

void outer_gae_into(const OuterGaeInput& in, double gamma, double gae_lambda, TruncationMode mode,
                    OuterGaeResult& out) {
  const int T = in.n_steps, N = in.n_envs;
  const size_t n = static_cast<size_t>(T) * N;
  if (in.rewards.size() != n || in.values.size() != n || in.terminated.size() != n ||
      in.truncated.size() != n || in.last_values.size() != static_cast<size_t>(N))
    throw std::invalid_argument("outer_gae: array sizes do not match n_steps x n_envs");
  if (mode == TruncationMode::kBootstrapTruncated && in.truncation_values.size() != n)
    throw std::invalid_argument("outer_gae: truncation_values needed for kBootstrapTruncated");
  out.advantages.assign(n, 0.0f);
  out.returns.assign(n, 0.0f);
  // Env by env (each env's recursion is independent), so the carry is one scalar.
  for (int e = 0; e < N; ++e) {
    double lastgaelam = 0.0;
    for (int t = T - 1; t >= 0; --t) {
      const size_t i = static_cast<size_t>(t) * N + e;
      const bool done = in.terminated[i] || in.truncated[i];
      double next_value = (t == T - 1) ? in.last_values[e] : in.values[i + N];
      double bootstrap;  // the (1 - term_t) factor of SPEC 5
      if (mode == TruncationMode::kDppo) {
        bootstrap = done ? 0.0 : 1.0;
      } else {
        if (in.truncated[i] && !in.terminated[i]) next_value = in.truncation_values[i];
        bootstrap = in.terminated[i] ? 0.0 : 1.0;
      }
      const double nonterminal = done ? 0.0 : 1.0;  // cuts the recursion at episode ends
      const double delta = in.rewards[i] + gamma * next_value * bootstrap - in.values[i];
      lastgaelam = delta + gamma * gae_lambda * nonterminal * lastgaelam;
      out.advantages[i] = static_cast<float>(lastgaelam);
      out.returns[i] = static_cast<float>(lastgaelam + in.values[i]);
    }
  }
}

std::vector<float> inner_gae(const std::vector<float>& chain_values, int n_decisions, int k_ft,
                             double lambda_in) {
  std::vector<float> out;
  inner_gae_into(chain_values, n_decisions, k_ft, lambda_in, out);
  return out;
}

void inner_gae_into(const std::vector<float>& chain_values, int n_decisions, int k_ft, double lambda_in,
                    std::vector<float>& out) {
  if (chain_values.size() != static_cast<size_t>(n_decisions) * (k_ft + 1))
    throw std::invalid_argument("inner_gae: chain_values must be B x (K_ft + 1)");
  out.resize(static_cast<size_t>(n_decisions) * k_ft);
  for (int b = 0; b < n_decisions; ++b) {
    const size_t base = static_cast<size_t>(b) * (k_ft + 1);
    double a = 0.0;  // A_in_{K_ft} = 0
    for (int k = k_ft - 1; k >= 0; --k) {
      // SPEC 6.3: delta_k = V_{k+1} - V_k (V_{K_ft} = Qhat in the last column).
      const double delta = static_cast<double>(chain_values[base + k + 1]) - chain_values[base + k];
      a = delta + lambda_in * a;
      out[static_cast<size_t>(b) * k_ft + k] = static_cast<float>(a);
    }
  }
}

std::vector<float> inner_gae_gaussian(int n_decisions, int k_ft, double lambda_in,
                                      PhiloxStream& rng) {
  std::vector<float> out;
  inner_gae_gaussian_into(n_decisions, k_ft, lambda_in, rng, out);
  return out;
}

void inner_gae_gaussian_into(int n_decisions, int k_ft, double lambda_in, PhiloxStream& rng,
                             std::vector<float>& out) {
  out.resize(static_cast<size_t>(n_decisions) * k_ft);
  // Each chain's K_ft normals are drawn first (overall draw order (b, k)), then the
  // recursion runs backwards over them; a stack array (K_ft is small) avoids a heap buffer.
  constexpr int kMaxK = 1024;
  if (k_ft > kMaxK) throw std::invalid_argument("inner_gae_gaussian: ft_denoising_steps above 1024");
  for (int b = 0; b < n_decisions; ++b) {
    double d[kMaxK];
    for (int k = 0; k < k_ft; ++k) d[k] = rng.normal();
    double a = 0.0;
    for (int k = k_ft - 1; k >= 0; --k) {
      a = d[k] + lambda_in * a;
      out[static_cast<size_t>(b) * k_ft + k] = static_cast<float>(a);
    }
  }
}

double sample_sd(const std::vector<float>& x) {
  if (x.size() < 2) return 0.0;
  double mean = 0.0;
  for (float v : x) mean += v;
  mean /= static_cast<double>(x.size());
  double ss = 0.0;
  for (float v : x) ss += (v - mean) * (v - mean);
  return std::sqrt(ss / static_cast<double>(x.size() - 1));
}

double population_sd(const std::vector<float>& x) {
  if (x.empty()) return 0.0;
  double mean = 0.0;
  for (float v : x) mean += v;
  mean /= static_cast<double>(x.size());
  double ss = 0.0;
  for (float v : x) ss += (v - mean) * (v - mean);
  return std::sqrt(ss / static_cast<double>(x.size()));
}

double inner_outer_correlation(const std::vector<float>& outer_adv, const std::vector<float>& inner_adv) {
  const size_t B = outer_adv.size();
  if (B < 2 || inner_adv.size() % B != 0) throw std::invalid_argument("inner_outer_correlation: sizes");
  const size_t K = inner_adv.size() / B;
  // The chain sums are recomputed in the second pass rather than stored (no allocation).
  auto chain_sum = [&](size_t b) {
    double s = 0.0;
    for (size_t k = 0; k < K; ++k) s += inner_adv[b * K + k];
    return s;
  };
  double mi = 0, mo = 0;
  for (size_t b = 0; b < B; ++b) {
    mi += chain_sum(b);
    mo += outer_adv[b];
  }
  mi /= B;
  mo /= B;
  double sio = 0, sii = 0, soo = 0;
  for (size_t b = 0; b < B; ++b) {
    const double in_b = chain_sum(b);
    sio += (in_b - mi) * (outer_adv[b] - mo);
    sii += (in_b - mi) * (in_b - mi);
    soo += (outer_adv[b] - mo) * (outer_adv[b] - mo);
  }
  if (!(sii > 0) || !(soo > 0)) return std::numeric_limits<double>::quiet_NaN();
  return sio / std::sqrt(sii * soo);
}

double scale_match(const std::vector<float>& outer_adv, const std::vector<float>& inner_adv) {
  const double sd_in = sample_sd(inner_adv);
  if (!(sd_in > 1e-12)) return 0.0;
  return sample_sd(outer_adv) / sd_in;
}

double scale_match_authors(const std::vector<float>& outer_adv, const std::vector<float>& inner_adv) {
  return (population_sd(outer_adv) + 1e-8) / (population_sd(inner_adv) + 1e-8);
}

void same_sd_noise_into(size_t n, double target_sd, PhiloxStream& rng, std::vector<float>& out) {
  out.resize(n);
  for (auto& v : out) v = static_cast<float>(rng.normal());
  const double f = target_sd / (population_sd(out) + 1e-8);
  for (auto& v : out) v = static_cast<float>(v * f);
}

std::vector<float> combine_advantages(const std::vector<float>& outer_adv,
                                      const std::vector<float>& inner_adv, int k_ft,
                                      double alpha, double c) {
  std::vector<float> out;
  combine_advantages_into(outer_adv, inner_adv, k_ft, alpha, c, out);
  return out;
}

void combine_advantages_into(const std::vector<float>& outer_adv, const std::vector<float>& inner_adv,
                             int k_ft, double alpha, double c, std::vector<float>& out) {
  if (inner_adv.size() != outer_adv.size() * static_cast<size_t>(k_ft))
    throw std::invalid_argument("combine_advantages: inner must be B x K_ft");
  out.resize(inner_adv.size());
  const float w = static_cast<float>(alpha * c);
  for (size_t b = 0; b < outer_adv.size(); ++b)
    for (int k = 0; k < k_ft; ++k) {
      const size_t i = b * k_ft + k;
      out[i] = outer_adv[b] + w * inner_adv[i];
    }
}

std::vector<float> repeat_over_chain(const std::vector<float>& outer_adv, int k_ft) {
  std::vector<float> out;
  repeat_over_chain_into(outer_adv, k_ft, out);
  return out;
}

void repeat_over_chain_into(const std::vector<float>& outer_adv, int k_ft, std::vector<float>& out) {
  out.resize(outer_adv.size() * k_ft);
  for (size_t b = 0; b < outer_adv.size(); ++b)
    for (int k = 0; k < k_ft; ++k) out[b * k_ft + k] = outer_adv[b];
}

FlatGaeResult flat_gae(int n_steps, int n_envs, int k_ft, const std::vector<float>& rewards,
                       const std::vector<float>& flat_values, const std::vector<float>& last_values,
                       const std::vector<uint8_t>& dones, double gamma, double gae_lambda) {
  FlatGaeResult out;
  flat_gae_into(n_steps, n_envs, k_ft, rewards, flat_values, last_values, dones, gamma, gae_lambda, out);
  return out;
}

void flat_gae_into(int n_steps, int n_envs, int k_ft, const std::vector<float>& rewards,
                   const std::vector<float>& flat_values, const std::vector<float>& last_values,
                   const std::vector<uint8_t>& dones, double gamma, double gae_lambda, FlatGaeResult& out) {
  const size_t B = static_cast<size_t>(n_steps) * n_envs;
  if (rewards.size() != B || dones.size() != B || flat_values.size() != B * k_ft ||
      last_values.size() != static_cast<size_t>(n_envs))
    throw std::invalid_argument("flat_gae: array sizes do not match");
  out.advantages.assign(B * k_ft, 0.0f);
  out.returns.assign(B * k_ft, 0.0f);
  for (int e = 0; e < n_envs; ++e) {
    double lastgaelam = 0.0;
    for (int t = n_steps - 1; t >= 0; --t) {
      const size_t b = static_cast<size_t>(t) * n_envs + e;
      for (int k = k_ft - 1; k >= 0; --k) {
        const size_t i = b * k_ft + k;
        double delta, carry;
        if (k == k_ft - 1) {  // chain boundary: env reward, discount, episode end
          const double nonterminal = dones[b] ? 0.0 : 1.0;
          const double next_v =
              (t == n_steps - 1) ? last_values[e] : flat_values[(b + n_envs) * k_ft + 0];
          delta = rewards[b] + gamma * next_v * nonterminal - flat_values[i];
          carry = gamma * gae_lambda * nonterminal;
        } else {  // inside the chain: zero reward, no discount
          delta = static_cast<double>(flat_values[i + 1]) - flat_values[i];
          carry = gae_lambda;
        }
        lastgaelam = delta + carry * lastgaelam;
        out.advantages[i] = static_cast<float>(lastgaelam);
        out.returns[i] = static_cast<float>(lastgaelam + flat_values[i]);
      }
    }
  }
}

}  // namespace dia::finetune
