#include "runtime/policy.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>
#include <new>
#include <stdexcept>
#include <vector>

#include "runtime/batch_split.h"
#include "runtime/bf16.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/isa.h"
#include "runtime/kernels.h"
#include "runtime/kernels_bf16.h"
#include "runtime/normalization.h"
#include "runtime/rng.h"
#include "runtime/time_embedding.h"

namespace dia {

using kernels::AlignedFloats;
using kernels::PackedLinear;
using kernels::round_up;

namespace {
// docs/RNG.md: the runtime's Philox stream words are s0 = draw index, s1 = kNoiseTag | group.
constexpr uint32_t kNoiseTag = 0x52540000u;  // "RT" in the high half: the runtime's stream
constexpr float kDeterministicStdFloor = 1e-3f;  // SPEC 3
}  // namespace

void runtime_noise(uint64_t seed, uint64_t call, uint32_t draw, size_t count, float* out) {
  float w[4];
  for (size_t g = 0; g * 4 < count; ++g) {
    philox_normal4(seed, call, draw, kNoiseTag | static_cast<uint32_t>(g), w);
    const size_t m = std::min<size_t>(4, count - g * 4);
    for (size_t l = 0; l < m; ++l) out[g * 4 + l] = w[l];
  }
}

namespace detail {

// One actor, prepacked. The first layer's weight W = [Wx | Wt | Wo] (input order of SPEC 2)
// is split: Wx is applied every step, Wo once per chain (obs contribution), and
// b + Wt temb(t) is precomputed for every t (tb).
// With DPPO's cond_mlp the encoder runs once per chain, like Wo: Wo then reads its output.
// norms (DPPO's use_layernorm) point into PolicyImpl::model; NULL when the MLP has none,
// which keeps the original path (and its speed) for every checkpoint without them.
struct ActorPacked {
  Activation activation = Activation::kMish;
  bool residual = true;
  int num_layers = 0;
  PackedLinear first_x, first_obs;
  std::vector<PackedLinear> rest;  // layers 1 .. L-1
  AlignedFloats tb;                // K x h1_pad
  int h1_pad = 0;
  const std::vector<LayerNormWeights>* norms = nullptr;
  std::vector<PackedLinear> cond;  // cond_mlp layers, empty = none
  const std::vector<LayerNormWeights>* cond_norms = nullptr;
  Activation cond_activation = Activation::kMish;
};

struct PolicyImpl {
  PolicyModel model;
  const kernels::KernelSet* ks = nullptr;  // the kernel path (runtime/isa.h), chosen at load
  StepCoefficients coef;
  // The actors packed per weight format: packed[0] float32, packed[1] bf16 (issue 13 item
  // 3). The checkpoint's own format is packed at load; the other one by the first session
  // that asks for it (std::call_once: session creation may allocate and lock, act may
  // not), so a policy that only ever runs one format holds one copy. Both have the same
  // panel heights, hence the same H, A_pad and h1_pad.
  bool stored_bf16 = false;
  mutable ActorPacked packed[2][2];
  mutable std::once_flag pack_once[2];
  int A = 0, O = 0;            // Ta*Da, To*Do
  int A_pad = 0, O_pad = 0;    // padded strides of x/eps and obs buffers
  int H = 0;                   // stride of hidden buffers: max out_pad over every layer
  int K = 0, K_ft = 0;
  std::vector<float> std_explore, std_deterministic;  // s per t (SPEC 3)
};

namespace {

double mish_d(double x) { return x * std::tanh(std::log1p(std::exp(x))); }

// SPEC 2: the sinusoid (runtime/time_embedding.h, shared with the trainer), then
// Linear(d,2d) -> Mish -> Linear(2d,d). In double, once per t at load.
std::vector<double> time_embedding(const DiffusionMlpWeights& a, int t) {
  std::vector<double> e(static_cast<size_t>(a.time_dim));
  sinusoidal_embedding(t, a.time_dim, [&](int k, double v) { e[static_cast<size_t>(k)] = v; });
  auto lin = [](const LinearWeights& w, const std::vector<double>& x) {
    std::vector<double> y(static_cast<size_t>(w.out));
    for (int r = 0; r < w.out; ++r) {
      double acc = w.bias[static_cast<size_t>(r)];
      for (int c = 0; c < w.in; ++c)
        acc += static_cast<double>(w.weight[static_cast<size_t>(r) * w.in + c]) * x[static_cast<size_t>(c)];
      y[static_cast<size_t>(r)] = acc;
    }
    return y;
  };
  std::vector<double> h = lin(a.time_fc1, e);
  for (double& v : h) v = mish_d(v);
  return lin(a.time_fc2, h);
}

// bf16: the Linear weights rounded to bf16 (kernels_bf16.h), and tb computed from the
// bf16-rounded time columns Wt too, so that a session in bf16 mode on a float32 checkpoint
// and one on the converted checkpoint run exactly the same numbers.
void pack_actor(const kernels::KernelSet& ks, const DiffusionMlpWeights& a, int A, int O, int K,
                bool bf16, ActorPacked& out) {
  auto pack = [&](const LinearWeights& l, int c0, int cols, bool with_bias) {
    return bf16 ? kernels::pack_linear_bf16(ks, l, c0, cols, with_bias)
                : kernels::pack_linear(ks, l, c0, cols, with_bias);
  };
  const auto& L = a.mlp.layers;
  out.activation = a.mlp.activation;
  out.residual = a.mlp.residual_style;
  out.num_layers = static_cast<int>(L.size());
  out.norms = a.mlp.layer_norms.empty() ? nullptr : &a.mlp.layer_norms;
  out.cond.clear();
  out.cond_norms = nullptr;
  int cond_width = O;
  if (a.cond_mlp) {
    for (const LinearWeights& l : a.cond_mlp->layers)
      out.cond.push_back(pack(l, 0, l.in, true));
    if (!a.cond_mlp->layer_norms.empty()) out.cond_norms = &a.cond_mlp->layer_norms;
    out.cond_activation = a.cond_mlp->activation;
    cond_width = a.cond_mlp->layers.back().out;
  }
  const int d = a.time_dim;
  out.first_x = pack(L[0], 0, A, /*with_bias=*/false);
  out.first_obs = pack(L[0], A + d, cond_width, /*with_bias=*/false);
  out.rest.clear();
  for (size_t i = 1; i < L.size(); ++i) out.rest.push_back(pack(L[i], 0, L[i].in, true));
  out.h1_pad = out.first_x.out_pad;
  out.tb = AlignedFloats(static_cast<size_t>(K) * out.h1_pad);
  const LinearWeights& w = L[0];
  for (int t = 0; t < K; ++t) {
    const std::vector<double> e = time_embedding(a, t);
    for (int r = 0; r < w.out; ++r) {
      double acc = w.bias[static_cast<size_t>(r)];
      for (int c = 0; c < d; ++c) {
        const float wt = w.weight[static_cast<size_t>(r) * w.in + A + c];
        acc += static_cast<double>(bf16 ? bf16_round(wt) : wt) * e[static_cast<size_t>(c)];
      }
      out.tb[static_cast<size_t>(t) * out.h1_pad + r] = static_cast<float>(acc);
    }
  }
}

}  // namespace

// Packs (once per policy and format) and returns the actors of a weight format.
const ActorPacked* actors_of(const PolicyImpl& P, bool bf16) {
  const int f = bf16 ? 1 : 0;
  std::call_once(P.pack_once[f], [&] {
    pack_actor(*P.ks, P.model.actor_pretrained, P.A, P.O, P.K, bf16, P.packed[f][0]);
    pack_actor(*P.ks, P.model.actor_finetuned, P.A, P.O, P.K, bf16, P.packed[f][1]);
  });
  return P.packed[f];
}

struct SessionImpl {
  const Policy* policy = nullptr;
  const PolicyImpl* P = nullptr;
  const ActorPacked* actor = nullptr;  // [2]: this session's weight format's actors
  bool bf16 = false;
  SessionOptions options;
  uint64_t seed = 0;
  uint64_t counter = 0;
  size_t max_batch = 1;
  const float* s_mode = nullptr;  // sampling std per t of this session's mode
  AlignedFloats obs_n, obsc[2], x, eps, h, u, v, z;
  AlignedFloats act_n;  // n * A: normalised actions before un-normalisation

  // The anytime chain (act_begin / act_step / act_end): its state lives in sample 0 of
  // obs_n, obsc and x between calls; any_chain records its chain whether or not act_end
  // asks for it (a copy of A floats per fine-tuned step).
  enum class Anytime { kIdle, kRunning } any_state = Anytime::kIdle;
  int any_k = 0;            // denoising steps done of this chain
  uint64_t any_seed = 0;    // the noise key and call index the chain was begun with
  uint64_t any_call = 0;
  AlignedFloats any_chain;  // chain_size floats

  // Batch split (issue 13 item 2): part 0 of a split batch runs on this session's buffers
  // on the caller's thread, part p >= 1 on split's worker p with the buffers of lanes[p-1]
  // (a threads = 1 session of the same policy and mode, sized for its share of max_batch):
  // every part needs its own scratch, the noise z included. parts[p] is that part's
  // SessionImpl. lanes is declared before split so that the workers are joined first.
  std::vector<std::unique_ptr<Session>> lanes;
  std::vector<SessionImpl*> parts;
  std::unique_ptr<BatchSplit> split;

  // eps[j] = actor(x[j], t, obs) for j < n; obsc[a] must hold the obs contribution.
  void forward(int a, size_t n, int t) {
    const ActorPacked& ac = actor[a];
    const size_t H = static_cast<size_t>(P->H), Ap = static_cast<size_t>(P->A_pad);
    kernels::linear(ac.first_x, n, x.data(), Ap, h.data(), H,
                    ac.tb.data() + static_cast<size_t>(t) * ac.h1_pad, obsc[a].data(), H);
    if (ac.num_layers == 1) {
      for (size_t j = 0; j < n; ++j) std::memcpy(eps.data() + j * Ap, h.data() + j * H, sizeof(float) * P->A);
      return;
    }
    const size_t nb = n * H;
    const size_t L = ac.rest.size();  // rest[L-1] is the output layer
    if (ac.norms) {
      forward_with_norms(ac, n);
      return;
    }
    if (ac.residual) {
      // SPEC 2 / DPPO ResidualMLP: no activation after the first Linear; each block is
      // y = x + L2(act(L1(act(x)))); the output Linear reads the last block's sum.
      for (size_t b = 0; b + 1 < L; b += 2) {
        kernels::activate_copy(*P->ks, ac.activation, h.data(), u.data(), nb);
        kernels::linear(ac.rest[b], n, u.data(), H, v.data(), H, ac.rest[b].bias.data(), nullptr, 0);
        kernels::activate(*P->ks, ac.activation, v.data(), nb);
        kernels::linear(ac.rest[b + 1], n, v.data(), H, h.data(), H, ac.rest[b + 1].bias.data(), h.data(), H);
      }
      kernels::linear(ac.rest[L - 1], n, h.data(), H, eps.data(), Ap, ac.rest[L - 1].bias.data(), nullptr, 0);
    } else {
      // DPPO MLP: Linear + act per hidden width, then the output Linear (identity).
      float* cur = h.data();
      float* nxt = u.data();
      kernels::activate(*P->ks, ac.activation, cur, nb);
      for (size_t i = 0; i + 1 < L; ++i) {
        kernels::linear(ac.rest[i], n, cur, H, nxt, H, ac.rest[i].bias.data(), nullptr, 0);
        kernels::activate(*P->ks, ac.activation, nxt, nb);
        std::swap(cur, nxt);
      }
      kernels::linear(ac.rest[L - 1], n, cur, H, eps.data(), Ap, ac.rest[L - 1].bias.data(), nullptr, 0);
    }
  }

  // forward() past the first Linear (in h) for an MLP with layer_norms (model.h): the same
  // structure with each norm where DPPO applies it.
  void forward_with_norms(const ActorPacked& ac, size_t n) {
    const size_t H = static_cast<size_t>(P->H), Ap = static_cast<size_t>(P->A_pad);
    const size_t nb = n * H;
    const size_t L = ac.rest.size();
    const std::vector<LayerNormWeights>& N = *ac.norms;
    auto norm = [&](const LayerNormWeights& ln, int width, const float* src, float* dst) {
      kernels::layer_norm(ln.weight.data(), ln.bias.data(), ln.eps, width, n, src, dst, H);
    };
    if (ac.residual) {
      // Block b: y = x + L2(act(norm2(L1(act(norm1(x)))))), norms 2b and 2b+1.
      for (size_t b = 0; b + 1 < L; b += 2) {
        norm(N[b], ac.rest[b].in, h.data(), u.data());
        kernels::activate(*P->ks, ac.activation, u.data(), nb);
        kernels::linear(ac.rest[b], n, u.data(), H, v.data(), H, ac.rest[b].bias.data(), nullptr,
                        0);
        norm(N[b + 1], ac.rest[b].out, v.data(), v.data());
        kernels::activate(*P->ks, ac.activation, v.data(), nb);
        kernels::linear(ac.rest[b + 1], n, v.data(), H, h.data(), H, ac.rest[b + 1].bias.data(),
                        h.data(), H);
      }
      kernels::linear(ac.rest[L - 1], n, h.data(), H, eps.data(), Ap, ac.rest[L - 1].bias.data(),
                      nullptr, 0);
    } else {
      // Hidden layer i: Linear, norm i, act.
      float* cur = h.data();
      float* nxt = u.data();
      norm(N[0], ac.first_x.out, cur, cur);
      kernels::activate(*P->ks, ac.activation, cur, nb);
      for (size_t i = 0; i + 1 < L; ++i) {
        kernels::linear(ac.rest[i], n, cur, H, nxt, H, ac.rest[i].bias.data(), nullptr, 0);
        norm(N[i + 1], ac.rest[i].out, nxt, nxt);
        kernels::activate(*P->ks, ac.activation, nxt, nb);
        std::swap(cur, nxt);
      }
      kernels::linear(ac.rest[L - 1], n, cur, H, eps.data(), Ap, ac.rest[L - 1].bias.data(),
                      nullptr, 0);
    }
  }

  // obsc[a] = Wo obs, or Wo cond_mlp(obs) with DPPO's observation encoder (once per chain;
  // the encoder's hidden values use u and v, which forward() overwrites anyway).
  void obs_contribution(int a, size_t n) {
    const ActorPacked& ac = actor[a];
    const size_t H = static_cast<size_t>(P->H);
    const float* in = obs_n.data();
    size_t ld = static_cast<size_t>(P->O_pad);
    if (!ac.cond.empty()) {
      const size_t nc = ac.cond.size();
      float* bufs[2] = {u.data(), v.data()};
      for (size_t i = 0; i < nc; ++i) {
        float* outp = bufs[i % 2];
        kernels::linear(ac.cond[i], n, in, ld, outp, H, ac.cond[i].bias.data(), nullptr, 0);
        if (i + 1 < nc) {  // DPPO's MLP: norm and activation on every layer but the last
          if (ac.cond_norms) {
            const LayerNormWeights& ln = (*ac.cond_norms)[i];
            kernels::layer_norm(ln.weight.data(), ln.bias.data(), ln.eps, ac.cond[i].out, n, outp,
                                outp, H);
          }
          kernels::activate(*P->ks, ac.cond_activation, outp, n * H);
        }
        in = outp;
        ld = H;
      }
    }
    kernels::linear(ac.first_obs, n, in, ld, obsc[a].data(), H, nullptr, nullptr, 0);
  }

  // SPEC 3 step on x[j] with eps[j], noise z already clipped, scale s.
  void step_sample(size_t j, int t, float s, const float* zc, float* mu_out) {
    const StepCoefficients& c = P->coef;
    const float c1 = c.x0_from_xt[static_cast<size_t>(t)], c2 = c.x0_from_eps[static_cast<size_t>(t)];
    const float c3 = c.mu_from_x0[static_cast<size_t>(t)], c4 = c.mu_from_xt[static_cast<size_t>(t)];
    const float dclip = P->model.ddpm.denoised_clip_value;
    float* xj = x.data() + j * static_cast<size_t>(P->A_pad);
    const float* ej = eps.data() + j * static_cast<size_t>(P->A_pad);
    for (int e = 0; e < P->A; ++e) {
      float x0 = c1 * xj[e] - c2 * ej[e];
      x0 = std::min(std::max(x0, -dclip), dclip);
      const float mu = c3 * x0 + c4 * xj[e];
      if (mu_out) mu_out[e] = mu;
      xj[e] = mu + s * zc[e];
    }
  }

  void draw_clipped(uint64_t key, uint64_t call, uint32_t draw, float* out) {
    runtime_noise(key, call, draw, static_cast<size_t>(P->A), out);
    const float rc = P->model.ddpm.randn_clip_value;
    for (int e = 0; e < P->A; ++e) out[e] = std::min(std::max(out[e], -rc), rc);
  }

  // The sampler (SPEC 3) on obs_n[0..n), noise of calls call0 .. call0+n-1, in three
  // parts so that the anytime act runs exactly this code, split at any step boundary:
  // sample_begin (obs contributions, initial latent), sample_steps (steps k0 .. k1-1 of
  // the K, k = K-1-t), sample_finish (final clip, the K_ft = 0 chain entry). The whole
  // chain of a batch, split over threads or not, is sample_batch / sample_range below.

  void sample_begin(size_t n, uint64_t key, uint64_t call0) {
    const int K = P->K, K_ft = P->K_ft;
    const size_t Ap = static_cast<size_t>(P->A_pad);
    if (K > K_ft) obs_contribution(static_cast<int>(ActorId::kPretrained), n);
    if (K_ft > 0) obs_contribution(static_cast<int>(ActorId::kFinetuned), n);
    for (size_t j = 0; j < n; ++j) draw_clipped(key, call0 + j, 0, x.data() + j * Ap);
  }

  void record(size_t n, float* chain, int entry) {
    const size_t A = static_cast<size_t>(P->A), Ap = static_cast<size_t>(P->A_pad);
    const size_t clen = static_cast<size_t>(P->K_ft + 1) * A;
    for (size_t j = 0; j < n; ++j)
      std::memcpy(chain + j * clen + static_cast<size_t>(entry) * A, x.data() + j * Ap, sizeof(float) * A);
  }

  void sample_steps(size_t n, int k0, int k1, uint64_t key, uint64_t call0, float* chain) {
    const int K = P->K, K_ft = P->K_ft, A = P->A;
    for (int k = k0; k < k1; ++k) {
      const int t = K - 1 - k;
      const int a = t < K_ft ? static_cast<int>(ActorId::kFinetuned) : static_cast<int>(ActorId::kPretrained);
      if (chain && t == K_ft - 1) record(n, chain, 0);
      forward(a, n, t);
      const float s = s_mode[t];
      for (size_t j = 0; j < n; ++j) {
        if (s != 0.0f) {
          draw_clipped(key, call0 + j, static_cast<uint32_t>(1 + k), z.data());
        } else {
          std::memset(z.data(), 0, sizeof(float) * A);  // deterministic t = 0: no noise
        }
        step_sample(j, t, s, z.data(), nullptr);
      }
      if (chain && t < K_ft) record(n, chain, K_ft - t);
    }
  }

  void sample_finish(size_t n, float* actions_n, float* chain) {
    const int A = P->A;
    const size_t Ap = static_cast<size_t>(P->A_pad);
    // K_ft = 0: the chain's single entry is its last latent (dia.h: the last entry is the
    // normalised action before final_action_clip_value).
    if (chain && P->K_ft == 0) record(n, chain, 0);
    const auto& fc = P->model.ddpm.final_action_clip_value;
    for (size_t j = 0; j < n; ++j) {
      const float* xj = x.data() + j * Ap;
      float* out = actions_n + j * static_cast<size_t>(A);
      for (int e = 0; e < A; ++e) out[e] = fc ? std::min(std::max(xj[e], -*fc), *fc) : xj[e];
    }
  }

  // One act_batch's arguments, shared by the parts of a split.
  struct BatchJob {
    SessionImpl* owner;
    size_t n;
    const float* obs;  // n * O, raw or (normalized) already normalised
    bool normalized;
    float* actions;    // n * A, raw or normalised as obs
    float* chain;      // NULL or n * chain_size
    uint64_t key, call0;
  };

  // Samples [b, e) of a batch on this session's buffers (rows 0 .. e-b): sample b draws the
  // noise of call call0 + b whichever part runs it, and the kernels give a row the same
  // bits whatever its position and the row count (policy.h), so the split is invisible.
  void sample_range(const BatchJob& job, size_t b, size_t e) {
    if (e <= b) return;
    const size_t m = e - b, O = static_cast<size_t>(P->O), A = static_cast<size_t>(P->A);
    const size_t Op = static_cast<size_t>(P->O_pad);
    const size_t clen = static_cast<size_t>(P->K_ft + 1) * A;
    for (size_t j = 0; j < m; ++j) {
      const float* o = job.obs + (b + j) * O;
      if (job.normalized) {
        std::memcpy(obs_n.data() + j * Op, o, sizeof(float) * O);
      } else {
        policy->normalize_obs(1, o, obs_n.data() + j * Op);
      }
    }
    float* ch = job.chain ? job.chain + b * clen : nullptr;
    sample_begin(m, job.key, job.call0 + b);
    sample_steps(m, 0, P->K, job.key, job.call0 + b, ch);
    if (job.normalized) {
      sample_finish(m, job.actions + b * A, ch);
    } else {
      sample_finish(m, act_n.data(), ch);
      policy->unnormalize_action(m, act_n.data(), job.actions + b * A);
    }
  }

  static void run_part(void* context, int part) {
    const BatchJob& job = *static_cast<const BatchJob*>(context);
    const size_t T = job.owner->parts.size(), p = static_cast<size_t>(part);
    // Contiguous ranges [ceil(p n / T), ceil((p+1) n / T)): sizes differ by at most one,
    // none exceeds ceil(n / T) (what each lane is sized for), and with n < T the caller's
    // range 0 is never the empty one.
    const size_t n = job.n;
    job.owner->parts[p]->sample_range(job, (p * n + T - 1) / T, ((p + 1) * n + T - 1) / T);
  }

  // The chains of calls counter .. counter+n-1 (the counter is advanced by the caller).
  void sample_batch(size_t n, const float* obs_in, bool normalized, float* actions_out, float* chain) {
    BatchJob job{this, n, obs_in, normalized, actions_out, chain, seed, counter};
    if (!split || n < 2) {
      sample_range(job, 0, n);
      return;
    }
    split->run(&SessionImpl::run_part, &job);
  }
};

}  // namespace detail

// ---- Policy ------------------------------------------------------------------------

Policy::Policy() = default;
Policy::~Policy() = default;

std::unique_ptr<Policy> Policy::create(PolicyModel model, std::string* error) {
  return create(std::move(model), error, nullptr);
}

std::unique_ptr<Policy> Policy::create(PolicyModel model, std::string* error, Status* status) {
  // The kernel path: DIA_ISA if set, else the best this CPU runs (runtime/isa.h).
  kernels::Isa isa = kernels::Isa::kGeneric;
  std::string why;
  switch (kernels::isa_from_environment(&isa, &why)) {
    case kernels::IsaChoice::kOk:
      break;
    case kernels::IsaChoice::kUnknownName:
      if (status) *status = Status::kInvalidArgument;
      if (error) *error = why;
      return nullptr;
    case kernels::IsaChoice::kUnsupported:
      if (status) *status = Status::kUnsupported;
      if (error) *error = why;
      return nullptr;
  }
  return create(std::move(model), error, status, isa);
}

std::unique_ptr<Policy> Policy::create(PolicyModel model, std::string* error, Status* status,
                                       kernels::Isa isa) {
  auto fail = [&](Status s, const std::string& m) -> std::unique_ptr<Policy> {
    if (status) *status = s;
    if (error) *error = m;
    return nullptr;
  };
  try {
    if (!kernels::isa_supported(isa))
      return fail(Status::kUnsupported, std::string("kernel path ") + kernels::isa_name(isa) +
                                            " is not supported by this CPU");
    std::string msg;
    if (!checkpoint::validate(model, &msg)) return fail(Status::kBadCheckpoint, msg);
    // checkpoint::validate is the one semantic check (shapes, residual structure, schedule
    // and normalisation sizes, bounds): everything the kernels below rely on.
    const Dimensions& dm = model.dims;
    const int A = dm.horizon_steps * dm.action_dim;
    const int O = dm.cond_steps * dm.obs_dim;
    const int K = model.ddpm.denoising_steps;

    std::unique_ptr<Policy> p(new Policy());
    p->impl_ = std::make_unique<detail::PolicyImpl>();
    detail::PolicyImpl& I = *p->impl_;
    I.model = std::move(model);
    I.ks = &kernels::kernel_set(isa);
    I.A = A;
    I.O = O;
    I.K = K;
    I.K_ft = I.model.ddpm.ft_denoising_steps;
    I.A_pad = static_cast<int>(round_up(static_cast<size_t>(A), static_cast<size_t>(I.ks->panel)));
    I.O_pad = static_cast<int>(round_up(static_cast<size_t>(O), static_cast<size_t>(I.ks->lanes)));
    I.coef = step_coefficients(I.model.ddpm);
    I.stored_bf16 = checkpoint::actor_weights_bf16(I.model);
    const detail::ActorPacked* actors = detail::actors_of(I, I.stored_bf16);
    int H = 0;
    for (int ai = 0; ai < 2; ++ai) {
      const detail::ActorPacked& ac = actors[ai];
      H = std::max(H, ac.h1_pad);
      for (const auto& l : ac.rest) H = std::max(H, l.out_pad);
      for (const auto& l : ac.cond) H = std::max(H, l.out_pad);
    }
    I.H = H;
    I.std_explore.resize(static_cast<size_t>(K));
    I.std_deterministic.resize(static_cast<size_t>(K));
    for (int t = 0; t < K; ++t) {
      const float st = I.coef.std[static_cast<size_t>(t)];
      I.std_explore[static_cast<size_t>(t)] = std::max(st, I.model.ddpm.min_sampling_denoising_std);
      I.std_deterministic[static_cast<size_t>(t)] = t == 0 ? 0.0f : std::max(st, kDeterministicStdFloor);
    }
    if (status) *status = Status::kOk;
    return p;
  } catch (const std::bad_alloc&) {
    return fail(Status::kOutOfMemory, "out of memory while building the policy");
  } catch (const std::exception& e) {
    return fail(Status::kBadCheckpoint, e.what());
  } catch (...) {
    return fail(Status::kBadCheckpoint, "unknown error while building the policy");
  }
}

const PolicyModel& Policy::model() const { return impl_->model; }
kernels::Isa Policy::isa() const { return impl_->ks->isa; }
const StepCoefficients& Policy::coefficients() const { return impl_->coef; }
int Policy::obs_dim() const { return impl_->model.dims.obs_dim; }
int Policy::action_dim() const { return impl_->model.dims.action_dim; }
int Policy::horizon_steps() const { return impl_->model.dims.horizon_steps; }
int Policy::act_steps() const { return impl_->model.dims.act_steps; }
int Policy::cond_steps() const { return impl_->model.dims.cond_steps; }
int Policy::denoising_steps() const { return impl_->K; }
int Policy::ft_denoising_steps() const { return impl_->K_ft; }
int Policy::obs_size() const { return impl_->O; }
int Policy::action_size() const { return impl_->A; }
int Policy::chain_size() const { return (impl_->K_ft + 1) * impl_->A; }

void Policy::normalize_obs(size_t n, const float* raw, float* out) const {
  const Normalization& nm = impl_->model.normalization;
  const size_t Do = static_cast<size_t>(obs_dim());
  const size_t rows = n * static_cast<size_t>(cond_steps());
  if (nm.obs_scaling == ObsScaling::kDppoEpsilon) {
    for (size_t r = 0; r < rows; ++r)
      for (size_t d = 0; d < Do; ++d)
        out[r * Do + d] = normalize_value_dppo(raw[r * Do + d], nm.obs_min[d], nm.obs_max[d]);
    return;
  }
  for (size_t r = 0; r < rows; ++r)
    for (size_t d = 0; d < Do; ++d) {
      const float v = normalize_value(raw[r * Do + d], nm.obs_min[d], nm.obs_max[d]);
      out[r * Do + d] = std::min(std::max(v, -kObsClip), kObsClip);
    }
}

void Policy::normalize_action(size_t n, const float* raw, float* out) const {
  const Normalization& nm = impl_->model.normalization;
  const size_t Da = static_cast<size_t>(action_dim());
  const size_t rows = n * static_cast<size_t>(horizon_steps());
  for (size_t r = 0; r < rows; ++r)
    for (size_t d = 0; d < Da; ++d) out[r * Da + d] = normalize_value(raw[r * Da + d], nm.action_min[d], nm.action_max[d]);
}

void Policy::unnormalize_action(size_t n, const float* xn, float* raw) const {
  const Normalization& nm = impl_->model.normalization;
  const size_t Da = static_cast<size_t>(action_dim());
  const size_t rows = n * static_cast<size_t>(horizon_steps());
  for (size_t r = 0; r < rows; ++r)
    for (size_t d = 0; d < Da; ++d) {
      raw[r * Da + d] = unnormalize_value(xn[r * Da + d], nm.action_min[d], nm.action_max[d]);
    }
}

// ---- Session -----------------------------------------------------------------------

Session::Session(const Policy& policy, const SessionOptions& options)
    : impl_(std::make_unique<detail::SessionImpl>()) {
  if (options.max_batch < 1 || options.max_batch > kMaxBatch)
    throw std::invalid_argument("max_batch must be in [1, " + std::to_string(kMaxBatch) + "]");
  if (options.threads < 1 || options.threads > kMaxSessionThreads)
    throw std::invalid_argument("threads must be in [1, " + std::to_string(kMaxSessionThreads) + "]");
  if (options.weights != WeightFormat::kCheckpoint && options.weights != WeightFormat::kFp32 &&
      options.weights != WeightFormat::kBf16)
    throw std::invalid_argument("weights must be kCheckpoint, kFp32 or kBf16");
  detail::SessionImpl& S = *impl_;
  const detail::PolicyImpl& P = policy.impl();
  S.policy = &policy;
  S.P = &P;
  S.bf16 = options.weights == WeightFormat::kCheckpoint ? P.stored_bf16
                                                         : options.weights == WeightFormat::kBf16;
  S.actor = detail::actors_of(P, S.bf16);
  S.options = options;
  S.seed = options.seed;
  S.max_batch = static_cast<size_t>(options.max_batch);
  S.s_mode = options.deterministic ? P.std_deterministic.data() : P.std_explore.data();
  const size_t mb = S.max_batch, H = static_cast<size_t>(P.H);
  S.obs_n = AlignedFloats(mb * static_cast<size_t>(P.O_pad));
  S.obsc[0] = AlignedFloats(mb * H);
  S.obsc[1] = AlignedFloats(mb * H);
  S.x = AlignedFloats(mb * static_cast<size_t>(P.A_pad));
  S.eps = AlignedFloats(mb * static_cast<size_t>(P.A_pad));
  S.h = AlignedFloats(mb * H);
  S.u = AlignedFloats(mb * H);
  S.v = AlignedFloats(mb * H);
  S.z = AlignedFloats(round_up(static_cast<size_t>(P.A), 4));
  S.act_n = AlignedFloats(mb * static_cast<size_t>(P.A));
  S.any_chain = AlignedFloats(static_cast<size_t>(P.K_ft + 1) * static_cast<size_t>(P.A));
  // Batch split: more threads than max_batch could never get a sample.
  const size_t T = std::min(static_cast<size_t>(options.threads), mb);
  S.parts.push_back(&S);
  if (T > 1) {
    SessionOptions lane = options;
    lane.threads = 1;
    lane.max_batch = static_cast<int>((mb + T - 1) / T);
    for (size_t p = 1; p < T; ++p) {
      S.lanes.push_back(std::make_unique<Session>(policy, lane));
      S.parts.push_back(S.lanes.back()->impl_.get());
    }
    S.split = std::make_unique<BatchSplit>(static_cast<int>(T));
  }
}

Session::~Session() = default;

const Policy& Session::policy() const { return *impl_->policy; }
bool Session::weights_bf16() const { return impl_->bf16; }
bool Policy::stored_bf16() const { return impl_->stored_bf16; }
const SessionOptions& Session::options() const { return impl_->options; }
void Session::reseed(uint64_t seed) {
  impl_->seed = seed;
  impl_->counter = 0;
}
uint64_t Session::seed() const { return impl_->seed; }
uint64_t Session::counter() const { return impl_->counter; }
void Session::set_counter(uint64_t c) { impl_->counter = c; }
float Session::sampling_std(int t) const {
  return (t >= 0 && t < impl_->P->K) ? impl_->s_mode[t] : 0.0f;
}

namespace {
inline Status fail(Status s, const char* m, const char** message) {
  if (message) *message = m;
  return s;
}
// Fixed work: every value is checked (no early exit), so the time does not depend on data.
inline bool all_finite(const float* p, size_t count) {
  bool ok = true;
  for (size_t i = 0; i < count; ++i) ok &= std::isfinite(p[i]);
  return ok;
}
constexpr const char* kAnytimeBusy =
    "an anytime chain is in progress (finish it with act_end or drop it with act_cancel)";
}  // namespace

Status Session::act_batch(size_t n, const float* obs_raw, float* actions_raw, float* chain,
                          const char** message) {
  detail::SessionImpl& S = *impl_;
  if (S.any_state != detail::SessionImpl::Anytime::kIdle) return fail(Status::kCallOrder, kAnytimeBusy, message);
  if (!obs_raw || !actions_raw) return fail(Status::kNullArgument, "obs or actions is NULL", message);
  if (n < 1 || n > S.max_batch)
    return fail(Status::kInvalidArgument, "batch size n must be in [1, max_batch]", message);
  const size_t O = static_cast<size_t>(S.P->O);
  if (!all_finite(obs_raw, n * O))
    return fail(Status::kNonFinite, "observation holds NaN or Inf", message);
  S.sample_batch(n, obs_raw, /*normalized=*/false, actions_raw, chain);
  S.counter += n;
  return check_outputs(n, actions_raw, chain, message);
}

Status Session::act_batch_normalized(size_t n, const float* obs_normalized, float* actions_normalized,
                                     float* chain, const char** message) {
  detail::SessionImpl& S = *impl_;
  if (S.any_state != detail::SessionImpl::Anytime::kIdle) return fail(Status::kCallOrder, kAnytimeBusy, message);
  if (!obs_normalized || !actions_normalized)
    return fail(Status::kNullArgument, "obs or actions is NULL", message);
  if (n < 1 || n > S.max_batch)
    return fail(Status::kInvalidArgument, "batch size n must be in [1, max_batch]", message);
  const size_t O = static_cast<size_t>(S.P->O);
  if (!all_finite(obs_normalized, n * O))
    return fail(Status::kNonFinite, "observation holds NaN or Inf", message);
  S.sample_batch(n, obs_normalized, /*normalized=*/true, actions_normalized, chain);
  S.counter += n;
  return check_outputs(n, actions_normalized, chain, message);
}

// ---- Anytime act -----------------------------------------------------------------------
// The chain of one act call, cut at step boundaries: begin does what sample() does before
// its first step, each act_step runs the next steps of the same loop (sample_steps), end
// what follows the last. Same code on the same buffers, so the result is bit-identical to
// act() for the same seed and counter, whatever the split.

Status Session::act_begin(const float* obs_raw, const char** message) {
  detail::SessionImpl& S = *impl_;
  if (S.any_state != detail::SessionImpl::Anytime::kIdle)
    return fail(Status::kCallOrder, "act_begin: a chain is already in progress (act_end or act_cancel it first)",
                message);
  if (!obs_raw) return fail(Status::kNullArgument, "obs is NULL", message);
  if (!all_finite(obs_raw, static_cast<size_t>(S.P->O)))
    return fail(Status::kNonFinite, "observation holds NaN or Inf", message);
  S.policy->normalize_obs(1, obs_raw, S.obs_n.data());
  // The chain takes call index counter() now, as act() would: the k-th act or act_begin
  // that passed its checks draws noise k, also if the chain is later cancelled.
  S.any_seed = S.seed;
  S.any_call = S.counter;
  S.counter += 1;
  S.any_k = 0;
  S.sample_begin(1, S.any_seed, S.any_call);
  S.any_state = detail::SessionImpl::Anytime::kRunning;
  return Status::kOk;
}

Status Session::act_step(int max_steps, bool* done, const char** message) {
  detail::SessionImpl& S = *impl_;
  if (!done) return fail(Status::kNullArgument, "done is NULL", message);
  if (S.any_state != detail::SessionImpl::Anytime::kRunning)
    return fail(Status::kCallOrder, "act_step: no chain in progress (call act_begin first)", message);
  if (max_steps < 0) return fail(Status::kInvalidArgument, "max_steps must be >= 0", message);
  const int k1 = S.any_k + std::min(max_steps, S.P->K - S.any_k);
  S.sample_steps(1, S.any_k, k1, S.any_seed, S.any_call, S.any_chain.data());
  S.any_k = k1;
  *done = S.any_k == S.P->K;
  return Status::kOk;
}

Status Session::act_end(float* actions_raw, float* chain, const char** message) {
  detail::SessionImpl& S = *impl_;
  if (S.any_state != detail::SessionImpl::Anytime::kRunning)
    return fail(Status::kCallOrder, "act_end: no chain in progress (call act_begin first)", message);
  if (S.any_k < S.P->K)
    return fail(Status::kCallOrder, "act_end: the chain has steps left (call act_step until done)", message);
  if (!actions_raw) return fail(Status::kNullArgument, "actions is NULL", message);
  float* an = S.act_n.data();
  S.sample_finish(1, an, S.any_chain.data());
  S.policy->unnormalize_action(1, an, actions_raw);
  if (chain) std::memcpy(chain, S.any_chain.data(), sizeof(float) * static_cast<size_t>(S.policy->chain_size()));
  S.any_state = detail::SessionImpl::Anytime::kIdle;
  return check_outputs(1, actions_raw, chain, message);
}

void Session::act_cancel() { impl_->any_state = detail::SessionImpl::Anytime::kIdle; }
bool Session::act_in_progress() const {
  return impl_->any_state != detail::SessionImpl::Anytime::kIdle;
}
int Session::act_steps_done() const { return act_in_progress() ? impl_->any_k : 0; }

// The act half of the non-finite guard (issue 12): a model that passed load's magnitude
// checks can still overflow float32 somewhere in the network; the caller then gets
// kNonFinite, never kOk with NaN/Inf. One pass over the outputs, no early exit (fixed
// work). The counter has already advanced: the call consumed its noise, as a successful
// one does, so call k of a session always draws noise k (policy.h, dia.h).
Status Session::check_outputs(size_t n, const float* actions, const float* chain,
                              const char** message) const {
  const detail::SessionImpl& S = *impl_;
  bool ok = all_finite(actions, n * static_cast<size_t>(S.P->A));
  if (chain) ok &= all_finite(chain, n * static_cast<size_t>(S.policy->chain_size()));
  if (!ok) return fail(Status::kNonFinite, "the policy's output overflowed to NaN or Inf (checkpoint weights too large?)", message);
  return Status::kOk;
}

Status Session::predict_noise(ActorId actor, size_t n, const float* x_normalized, int t,
                              const float* obs_normalized, float* eps_out, const char** message) {
  detail::SessionImpl& S = *impl_;
  const detail::PolicyImpl& P = *S.P;
  if (S.any_state != detail::SessionImpl::Anytime::kIdle) return fail(Status::kCallOrder, kAnytimeBusy, message);
  if (!x_normalized || !obs_normalized || !eps_out)
    return fail(Status::kNullArgument, "a required pointer is NULL", message);
  if (n < 1 || n > S.max_batch)
    return fail(Status::kInvalidArgument, "batch size n must be in [1, max_batch]", message);
  if (t < 0 || t >= P.K) return fail(Status::kInvalidArgument, "t must be in [0, K)", message);
  const int a = static_cast<int>(actor);
  if (a != 0 && a != 1) return fail(Status::kInvalidArgument, "unknown actor", message);
  const size_t O = static_cast<size_t>(P.O), A = static_cast<size_t>(P.A);
  const size_t Ap = static_cast<size_t>(P.A_pad);
  for (size_t j = 0; j < n; ++j) {
    std::memcpy(S.obs_n.data() + j * static_cast<size_t>(P.O_pad), obs_normalized + j * O, sizeof(float) * O);
    std::memcpy(S.x.data() + j * Ap, x_normalized + j * A, sizeof(float) * A);
  }
  S.obs_contribution(a, n);
  S.forward(a, n, t);
  for (size_t j = 0; j < n; ++j) std::memcpy(eps_out + j * A, S.eps.data() + j * Ap, sizeof(float) * A);
  return Status::kOk;
}

Status Session::denoise_step(ActorId actor, size_t n, const float* x_t, int t, const float* obs_normalized,
                             const float* noise, float* x_next, float* mu_out, float* std_out,
                             bool exploring, const char** message) {
  detail::SessionImpl& S = *impl_;
  const detail::PolicyImpl& P = *S.P;
  if (!noise || !x_next) return fail(Status::kNullArgument, "a required pointer is NULL", message);
  // predict_noise leaves x_t in S.x and eps in S.eps.
  const size_t A = static_cast<size_t>(P.A), Ap = static_cast<size_t>(P.A_pad);
  float* eps_tmp = S.act_n.data();  // predict_noise's output copy (unused afterwards)
  const Status st = predict_noise(actor, n, x_t, t, obs_normalized, eps_tmp, message);
  if (st != Status::kOk) return st;
  const float s = exploring ? P.std_explore[static_cast<size_t>(t)] : P.std_deterministic[static_cast<size_t>(t)];
  const float rc = P.model.ddpm.randn_clip_value;
  for (size_t j = 0; j < n; ++j) {
    float* zc = S.z.data();
    for (size_t e = 0; e < A; ++e) zc[e] = std::min(std::max(noise[j * A + e], -rc), rc);
    S.step_sample(j, t, s, zc, mu_out ? mu_out + j * A : nullptr);
    std::memcpy(x_next + j * A, S.x.data() + j * Ap, sizeof(float) * A);
  }
  if (std_out) *std_out = s;
  return Status::kOk;
}

}  // namespace dia
