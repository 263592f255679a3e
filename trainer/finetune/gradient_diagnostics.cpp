// The D2 diagnostic (docs/FINETUNE.md, "Gradient directions"): do the inner advantages
// point the actor anywhere the outer ones do not, and is that direction reproducible?
#include "trainer/finetune/finetuner_impl.h"

namespace dia::finetune {

namespace {
double cosine(const std::vector<double>& a, const std::vector<double>& b) {
  double ab = 0, aa = 0, bb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    ab += a[i] * b[i];
    aa += a[i] * a[i];
    bb += b[i] * b[i];
  }
  return aa > 0 && bb > 0 ? ab / std::sqrt(aa * bb) : kNaN;
}
double norm(const std::vector<double>& a) {
  double s = 0;
  for (double x : a) s += x * x;
  return std::sqrt(s);
}
std::vector<double> add(std::vector<double> a, const std::vector<double>& b) {
  for (size_t i = 0; i < a.size(); ++i) a[i] += b[i];
  return a;
}
}  // namespace

// In groups of pair_cols consecutive pairs, as old_logprobs, so the chunks keep their width.
std::vector<double> Finetuner::Impl::policy_gradient(const std::vector<float>& adv, int half) {
  const RolloutBuffer& buf = cur.buf;
  const int total = buf.B() * K, G = pair_cols, N = cfg.n_envs;
  const nn::ParamList<float>& params = actor_opt.params();
  std::vector<double> grad(static_cast<size_t>(nn::param_count(params)), 0.0);
  ws.idx_pad.resize(static_cast<size_t>(G));
  std::vector<float> g(static_cast<size_t>(G));
  const LogprobSpec spec = lp_spec();
  for (int s = 0; s < total; s += G) {
    const int n = std::min(G, total - s);
    for (int i = 0; i < G; ++i) {
      ws.idx_pad[i] = i < n ? s + i : (cfg.pairs() ? s + n - 1 : s + n - K + i % K);
      const int p = ws.idx_pad[i], e = (p / K) % N;  // decision b = t * N + e
      const bool in = i < n && (half < 0 || (e < N / 2) == (half == 0));
      g[i] = in ? static_cast<float>(-adv[static_cast<size_t>(p)] / total) : 0.0f;
    }
    auto fill = [&](int c, StepBatch& sb) {
      const nn::Range r = pair_chunk(G, c);
      build_step_batch(buf, ws.idx_pad.data() + r.begin, r.size, sb.X, sb.XN, sb.OBS, sb.t);
    };
    chunked_actor->logprobs(*pool, spec, fill, true);
    chunked_actor->backward(*pool, spec, g);  // zeroes the actor's gradient first
    size_t o = 0;
    for (const auto& pr : params)
      for (Eigen::Index j = 0; j < pr.size; ++j) grad[o++] += pr.grad[j];
  }
  return grad;
}

GradientDiagnostics Finetuner::Impl::gradient_cosines() {
  const int B = cur.buf.B();
  GradientDiagnostics d;
  d.itr = itr;
  d.c = pending.c_b;
  d.sd_a_in = population_sd(cur.a_in);
  d.sd_a_out = population_sd(cur.outer.advantages);
  std::vector<float> out, in(static_cast<size_t>(B) * K), noise;
  repeat_over_chain_into(cur.outer.advantages, K, out);
  for (size_t i = 0; i < in.size(); ++i) in[i] = static_cast<float>(cfg.alpha * d.c * cur.a_in[i]);
  PhiloxStream rng(cfg.seed, 99);  // the control's own stream (this diagnostic only)
  same_sd_noise_into(in.size(), population_sd(in), rng, noise);
  const auto out0 = policy_gradient(out, 0), out1 = policy_gradient(out, 1);
  const auto in0 = policy_gradient(in, 0), in1 = policy_gradient(in, 1);
  const auto no0 = policy_gradient(noise, 0), no1 = policy_gradient(noise, 1);
  const auto g_out = add(out0, out1), g_in = add(in0, in1), g_noise = add(no0, no1);
  d.cos_in_out = cosine(g_in, g_out);
  d.cos_noise_out = cosine(g_noise, g_out);
  d.self_cos_out = cosine(out0, out1);
  d.self_cos_in = cosine(in0, in1);
  d.self_cos_noise = cosine(no0, no1);
  d.norm_in_over_out = norm(g_in) / norm(g_out);
  return d;
}

GradientDiagnostics Finetuner::diagnose_gradients() {
  Impl& s = *impl_;
  if (s.failed) throw TrainerFailedError("diagnose_gradients: the trainer failed earlier (" + s.failed_message + ")");
  if (!s.venv) throw std::logic_error("diagnose_gradients needs the built-in environments");
  if (!s.critics->has_dia || !s.cfg.authors())
    throw std::invalid_argument("diagnose_gradients: DIA's authors' recipe only (method dia, dia.recipe authors)");
  // Between iterations; after the last one too (the diagnostic runs one iteration more).
  if ((s.phase != Phase::kAct && s.phase != Phase::kDone) || s.iter_open)
    throw CallOrderError("diagnose_gradients: an iteration is half-way through act()/observe()");
  s.failed = true;  // whatever happens below, the trainer is mid-iteration afterwards
  s.failed_message = "diagnose_gradients consumed it";
  s.begin_iteration();
  s.rollout_builtin();
  IterationMetrics& m = s.pending;
  s.outer_advantages(m);
  s.update_q_authors(m);
  s.update_vk_authors(m);
  s.inner_advantages_authors(m);
  return s.gradient_cosines();
}

}  // namespace dia::finetune
