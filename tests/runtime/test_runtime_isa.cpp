// Run-time ISA dispatch (issue 13 item 1, runtime/isa.h): every kernel path this CPU runs
// gives the same bits as the portable generic path, kernel by kernel and for whole act
// calls (single and batch, deterministic and exploring, chains, every activation, LayerNorm
// and cond_mlp), and DIA_ISA forces a path or fails the load cleanly.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "runtime/isa.h"
#include "runtime/kernels.h"
#include "runtime/policy.h"

namespace {

using dia::kernels::Isa;
using dia::kernels::KernelSet;

const Isa kAll[] = {Isa::kGeneric, Isa::kAvx2, Isa::kAvx512, Isa::kAvx512Bf16};

// The paths compared against generic: every SIMD path this CPU runs.
std::vector<Isa> simd_paths() {
  std::vector<Isa> v;
  for (Isa i : {Isa::kAvx2, Isa::kAvx512, Isa::kAvx512Bf16})
    if (dia::kernels::isa_supported(i)) v.push_back(i);
  return v;
}

uint32_t bits(float f) {
  uint32_t b;
  std::memcpy(&b, &f, sizeof b);
  return b;
}

// Same bits, or both NaN (x86 leaves the payload of a NaN to operand order, which the
// compiler may swap in commutative operations; the runtime rejects NaN outputs anyway).
bool same(float a, float b) { return bits(a) == bits(b) || (std::isnan(a) && std::isnan(b)); }

// Restores DIA_ISA on scope exit.
struct EnvGuard {
  std::string old;
  bool had = false;
  EnvGuard() {
    if (const char* v = std::getenv("DIA_ISA")) {
      had = true;
      old = v;
    }
  }
  ~EnvGuard() {
    if (had)
      setenv("DIA_ISA", old.c_str(), 1);
    else
      unsetenv("DIA_ISA");
  }
};

TEST(Isa, TablesDescribeTheirPath) {
  for (Isa i : kAll) {
    const KernelSet& ks = dia::kernels::kernel_set(i);
    EXPECT_EQ(ks.isa, i);
    EXPECT_EQ(ks.panel, 2 * ks.lanes);
    EXPECT_STREQ(ks.name, dia::kernels::isa_name(i));
  }
  EXPECT_EQ(dia::kernels::kernel_set(Isa::kGeneric).lanes, 1);
  EXPECT_EQ(dia::kernels::kernel_set(Isa::kAvx2).lanes, 8);
  EXPECT_EQ(dia::kernels::kernel_set(Isa::kAvx512).lanes, 16);
  EXPECT_EQ(dia::kernels::kernel_set(Isa::kAvx512Bf16).lanes, 16);
  // AVX512_BF16 implies the AVX-512 path (it runs that path's fp32 kernels).
  if (dia::kernels::isa_supported(Isa::kAvx512Bf16)) {
    EXPECT_TRUE(dia::kernels::isa_supported(Isa::kAvx512));
  }
  EXPECT_TRUE(dia::kernels::isa_supported(Isa::kGeneric));
  EXPECT_TRUE(dia::kernels::isa_supported(dia::kernels::best_isa()));
  EXPECT_EQ(dia::kernels::simd_lanes(), dia::kernels::kernel_set(dia::kernels::best_isa()).lanes);
  std::printf("best kernel path on this CPU: %s; paths compared with generic:",
              dia::kernels::isa_name(dia::kernels::best_isa()));
  for (Isa i : simd_paths()) std::printf(" %s", dia::kernels::isa_name(i));
  std::printf("\n");
}

TEST(Isa, ParseAcceptsTheFourNamesAndRejectsOthers) {
  for (Isa i : kAll) {
    Isa got = Isa::kGeneric;
    std::string err;
    const auto c = dia::kernels::parse_isa(dia::kernels::isa_name(i), &got, &err);
    if (dia::kernels::isa_supported(i)) {
      EXPECT_EQ(c, dia::kernels::IsaChoice::kOk);
      EXPECT_EQ(got, i);
    } else {
      EXPECT_EQ(c, dia::kernels::IsaChoice::kUnsupported);
      EXPECT_NE(err.find("does not support"), std::string::npos) << err;
    }
  }
  for (const char* bad : {"avx1024", "AVX2", "sse", " avx2", "avx2 "}) {
    Isa got = Isa::kAvx2;
    std::string err;
    EXPECT_EQ(dia::kernels::parse_isa(bad, &got, &err), dia::kernels::IsaChoice::kUnknownName)
        << bad;
    EXPECT_EQ(got, Isa::kAvx2);  // untouched
    EXPECT_NE(err.find(bad), std::string::npos) << err;
    EXPECT_NE(err.find("avx512bf16, avx512, avx2 or generic"), std::string::npos) << err;
  }
  Isa got = Isa::kGeneric;
  EXPECT_EQ(dia::kernels::parse_isa(nullptr, &got, nullptr), dia::kernels::IsaChoice::kOk);
  EXPECT_EQ(got, dia::kernels::best_isa());
  EXPECT_EQ(dia::kernels::parse_isa("", &got, nullptr), dia::kernels::IsaChoice::kOk);
  EXPECT_EQ(got, dia::kernels::best_isa());
}

// Mish (polynomial exp) and ReLU over a dense sweep and the edge values: same bits.
TEST(Isa, ActivationsBitIdenticalToGeneric) {
  std::vector<float> in;
  for (int i = -300000; i <= 300000; ++i)
    in.push_back(static_cast<float>(i) * 3.3e-4f);  // [-99, 99]
  const float inf = std::numeric_limits<float>::infinity();
  for (float v :
       {0.0f, -0.0f, 1e-40f, -1e-40f, 20.0f, 20.000002f, 19.999998f, 87.3f, -87.3f, 88.3f, -88.4f,
        1e30f, -1e30f, std::numeric_limits<float>::max(), -std::numeric_limits<float>::max(), inf,
        -inf, std::numeric_limits<float>::quiet_NaN()})
    in.push_back(v);
  std::mt19937 g(7);
  std::normal_distribution<float> n(0.0f, 4.0f);
  for (int i = 0; i < 100000; ++i) in.push_back(n(g));
  while (in.size() % 16) in.push_back(0.5f);
  dia::kernels::AlignedFloats src(in.size()), ref(in.size()), out(in.size());
  std::memcpy(src.data(), in.data(), in.size() * sizeof(float));
  for (dia::Activation act : {dia::Activation::kMish, dia::Activation::kReLU}) {
    dia::kernels::activate_copy(dia::kernels::kernel_set(Isa::kGeneric), act, src.data(),
                                ref.data(), in.size());
    for (Isa isa : simd_paths()) {
      dia::kernels::activate_copy(dia::kernels::kernel_set(isa), act, src.data(), out.data(),
                                  in.size());
      size_t diff = 0;
      for (size_t i = 0; i < in.size(); ++i)
        if (!same(out[i], ref[i]) && diff++ < 5)
          ADD_FAILURE() << dia::kernels::isa_name(isa) << " act " << int(act) << " x=" << in[i]
                        << " got " << out[i] << " generic " << ref[i];
      EXPECT_EQ(diff, 0u) << dia::kernels::isa_name(isa);
      // The in-place form and the one-value helper agree too.
      dia::kernels::AlignedFloats tmp(in.size());
      std::memcpy(tmp.data(), in.data(), in.size() * sizeof(float));
      dia::kernels::activate(dia::kernels::kernel_set(isa), act, tmp.data(), in.size());
      EXPECT_EQ(std::memcmp(tmp.data(), out.data(), in.size() * sizeof(float)), 0);
    }
  }
  for (Isa isa : simd_paths())
    for (float x : {-3.0f, 0.7f, 19.5f})
      EXPECT_EQ(bits(dia::kernels::mish_kernel_scalar(dia::kernels::kernel_set(isa), x)),
                bits(dia::kernels::mish_kernel_scalar(dia::kernels::kernel_set(Isa::kGeneric), x)));
}

// linear() on odd shapes (in and out no multiple of any width), every batch size up to two
// full tiles plus a tail, each combination of init terms: the first `out` rows of every
// column equal the generic path's bits.
TEST(Isa, LinearBitIdenticalToGeneric) {
  std::mt19937 g(11);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (auto [in, out] : {std::pair{37, 45}, std::pair{8, 3}, std::pair{129, 100}}) {
    dia::LinearWeights w;
    w.in = in;
    w.out = out;
    for (int i = 0; i < in * out; ++i) w.weight.push_back(u(g));
    for (int i = 0; i < out; ++i) w.bias.push_back(u(g));
    const size_t ld = 160, nmax = 27;  // ld: a multiple of every panel, >= in and out_pad
    dia::kernels::AlignedFloats x(nmax * ld), init(nmax * ld);
    for (size_t i = 0; i < x.size(); ++i) {
      x[i] = u(g);
      init[i] = u(g);
    }
    const auto ref_pack =
        dia::kernels::pack_linear(dia::kernels::kernel_set(Isa::kGeneric), w, 0, in, true);
    for (Isa isa : simd_paths()) {
      const auto pk = dia::kernels::pack_linear(dia::kernels::kernel_set(isa), w, 0, in, true);
      ASSERT_EQ(pk.kernels, &dia::kernels::kernel_set(isa));
      ASSERT_EQ(pk.out_pad % dia::kernels::kernel_set(isa).panel, 0);
      for (size_t n = 1; n <= nmax; ++n)
        for (int mode = 0; mode < 4; ++mode) {
          const float* shared_r = (mode & 1) ? ref_pack.bias.data() : nullptr;
          const float* shared_p = (mode & 1) ? pk.bias.data() : nullptr;
          const float* sample = (mode & 2) ? init.data() : nullptr;
          dia::kernels::AlignedFloats yr(nmax * ld), yp(nmax * ld);
          dia::kernels::linear(ref_pack, n, x.data(), ld, yr.data(), ld, shared_r, sample, ld);
          dia::kernels::linear(pk, n, x.data(), ld, yp.data(), ld, shared_p, sample, ld);
          size_t diff = 0;
          for (size_t j = 0; j < n; ++j)
            for (int r = 0; r < out; ++r) diff += !same(yr[j * ld + r], yp[j * ld + r]);
          EXPECT_EQ(diff, 0u) << dia::kernels::isa_name(isa) << " in " << in << " out " << out
                              << " n " << n << " mode " << mode;
        }
    }
  }
}

// ---- Whole act calls ----------------------------------------------------------------

dia::LinearWeights random_linear(int in, int out, std::mt19937& g) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const float s = 1.0f / std::sqrt(static_cast<float>(in));
  dia::LinearWeights l;
  l.in = in;
  l.out = out;
  for (int i = 0; i < in * out; ++i) l.weight.push_back(s * u(g));
  for (int i = 0; i < out; ++i) l.bias.push_back(s * u(g));
  return l;
}

// Replaces an actor by DPPO's schema-2 shape: a cond_mlp encoder O -> 10 -> 5 and a head of
// width h (no multiple of 8) with LayerNorm everywhere DPPO puts one.
void schema2_actor(dia::DiffusionMlpWeights& a, int A, int O, int h, dia::Activation act,
                   bool residual, std::mt19937& g) {
  std::normal_distribution<float> nd(0.0f, 0.2f);
  auto norm = [&](int w, float eps) {
    dia::LayerNormWeights ln;
    ln.eps = eps;
    for (int i = 0; i < w; ++i) ln.weight.push_back(1.0f + nd(g));
    for (int i = 0; i < w; ++i) ln.bias.push_back(nd(g));
    return ln;
  };
  dia::MlpWeights cond;
  cond.residual_style = false;
  cond.activation = act;
  cond.layers = {random_linear(O, 10, g), random_linear(10, 5, g)};
  cond.layer_norms = {norm(10, 1e-5f)};
  a.cond_mlp = cond;
  dia::MlpWeights m;
  m.activation = act;
  m.residual_style = residual;
  m.layers.push_back(random_linear(A + a.time_dim + 5, h, g));
  for (int i = 0; i < 2; ++i) m.layers.push_back(random_linear(h, h, g));  // residual: one block
  m.layers.push_back(random_linear(h, A, g));
  const size_t norms = residual ? m.layers.size() - 2 : m.layers.size() - 1;
  for (size_t i = 0; i < norms; ++i) m.layer_norms.push_back(norm(h, 1e-5f));
  a.mlp = m;
}

struct Case {
  std::string name;
  dia::PolicyModel model;
};

std::vector<Case> cases() {
  std::vector<Case> v;
  {  // The Lift preset (shapes of the paper's Lift: residual [512]^3 Mish, K 20/10).
    auto s = *dia::checkpoint::preset_spec("lift");
    v.push_back({"lift", dia::checkpoint::make_random_model(s, 3)});
  }
  {  // Avoid dims, ReLU, narrower, with a final action clip.
    dia::checkpoint::RandomModelSpec s;
    s.mlp_dims = {72, 72, 72};
    s.final_action_clip_value = 0.9f;
    v.push_back({"avoid-relu-clip", dia::checkpoint::make_random_model(s, 4)});
  }
  for (dia::Activation act :
       {dia::Activation::kMish, dia::Activation::kReLU, dia::Activation::kELU,
        dia::Activation::kGELU, dia::Activation::kTanh, dia::Activation::kSoftplus}) {
    for (bool residual : {true, false}) {
      dia::checkpoint::RandomModelSpec s;
      s.obs_dim = 7, s.action_dim = 3, s.horizon_steps = 4, s.act_steps = 2, s.cond_steps = 2;
      s.denoising_steps = 12, s.ft_denoising_steps = 4;
      s.mlp_dims = {8, 8, 8};
      dia::PolicyModel m = dia::checkpoint::make_random_model(s, 5 + int(act));
      std::mt19937 g(static_cast<uint32_t>(17 + int(act)));
      schema2_actor(m.actor_pretrained, 12, 14, 41, act, residual, g);
      schema2_actor(m.actor_finetuned, 12, 14, 41, act, residual, g);
      m.normalization.obs_scaling = dia::ObsScaling::kDppoEpsilon;
      m.schema_version = dia::checkpoint::kSchemaVersion;
      v.push_back(
          {"schema2-act" + std::to_string(int(act)) + (residual ? "-res" : "-mlp"), std::move(m)});
    }
  }
  return v;
}

std::unique_ptr<dia::Policy> policy_on(const dia::PolicyModel& m, Isa isa) {
  std::string err;
  dia::Status st = dia::Status::kOk;
  auto p = dia::Policy::create(m, &err, &st, isa);
  EXPECT_TRUE(p) << err;
  if (p) {
    EXPECT_EQ(p->isa(), isa);
  }
  return p;
}

// Actions and chains of a fixed call sequence: three single acts, a batch of 5, one act;
// the batch split over `threads` (issue 13 item 2).
std::vector<float> run_calls(const dia::Policy& p, bool deterministic, int threads) {
  constexpr size_t kN = 5;
  dia::SessionOptions o;
  o.seed = 1234;
  o.deterministic = deterministic;
  o.max_batch = int(kN);
  o.threads = threads;
  dia::Session s(p, o);
  const size_t O = size_t(p.obs_size()), A = size_t(p.action_size()), C = size_t(p.chain_size());
  std::vector<float> obs(kN * O);
  std::mt19937 g(99);
  std::uniform_real_distribution<float> u(-1.5f, 1.5f);
  for (float& v : obs) v = u(g);
  std::vector<float> out, act(kN * A), chain(kN * C);
  auto keep = [&](size_t n) {
    out.insert(out.end(), act.begin(), act.begin() + long(n * A));
    out.insert(out.end(), chain.begin(), chain.begin() + long(n * C));
  };
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(s.act(obs.data() + i * O, act.data(), chain.data()), dia::Status::kOk);
    keep(1);
  }
  EXPECT_EQ(s.act_batch(kN, obs.data(), act.data(), chain.data()), dia::Status::kOk);
  keep(kN);
  EXPECT_EQ(s.act(obs.data(), act.data(), nullptr), dia::Status::kOk);
  keep(1);
  return out;
}

TEST(Isa, ActBitIdenticalToGenericOnEveryPath) {
  const auto paths = simd_paths();
  if (paths.empty()) GTEST_SKIP() << "this CPU runs no SIMD path (only generic)";
  for (const Case& c : cases()) {
    auto ref = policy_on(c.model, Isa::kGeneric);
    ASSERT_TRUE(ref);
    for (bool det : {true, false}) {
      const std::vector<float> want = run_calls(*ref, det, 1);
      for (Isa isa : paths) {
        auto p = policy_on(c.model, isa);
        ASSERT_TRUE(p);
        for (int threads : {1, 2}) {
          const std::vector<float> got = run_calls(*p, det, threads);
          ASSERT_EQ(got.size(), want.size());
          size_t diff = 0;
          for (size_t i = 0; i < got.size(); ++i) diff += bits(got[i]) != bits(want[i]);
          EXPECT_EQ(diff, 0u) << c.name << " on " << dia::kernels::isa_name(isa)
                              << (det ? " deterministic" : " exploring") << ", threads " << threads
                              << ": " << diff << " of " << got.size() << " floats differ";
        }
      }
    }
  }
}

// DIA_ISA picks the path of a policy built through create() (what dia_policy_load runs).
TEST(Isa, DiaIsaForcesEachSupportedPath) {
  EnvGuard guard;
  dia::checkpoint::RandomModelSpec s;
  s.mlp_dims = {16, 16, 16};
  const dia::PolicyModel m = dia::checkpoint::make_random_model(s, 8);
  for (Isa isa : kAll) {
    if (!dia::kernels::isa_supported(isa)) continue;
    setenv("DIA_ISA", dia::kernels::isa_name(isa), 1);
    std::string err;
    dia::Status st = dia::Status::kOk;
    auto p = dia::Policy::create(m, &err, &st);
    ASSERT_TRUE(p) << err;
    EXPECT_EQ(st, dia::Status::kOk);
    EXPECT_EQ(p->isa(), isa);
  }
  unsetenv("DIA_ISA");
  auto p = dia::Policy::create(m, nullptr);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->isa(), dia::kernels::best_isa());
}

TEST(Isa, BadDiaIsaFailsTheLoadWithAStatus) {
  EnvGuard guard;
  dia::checkpoint::RandomModelSpec s;
  s.mlp_dims = {16, 16, 16};
  const dia::PolicyModel m = dia::checkpoint::make_random_model(s, 8);
  setenv("DIA_ISA", "avx1024", 1);
  std::string err;
  dia::Status st = dia::Status::kOk;
  EXPECT_FALSE(dia::Policy::create(m, &err, &st));
  EXPECT_EQ(st, dia::Status::kInvalidArgument);
  EXPECT_NE(err.find("DIA_ISA='avx1024'"), std::string::npos) << err;
  // A path this CPU cannot run: only testable on a CPU without it.
  for (Isa isa : kAll) {
    if (dia::kernels::isa_supported(isa)) continue;
    setenv("DIA_ISA", dia::kernels::isa_name(isa), 1);
    EXPECT_FALSE(dia::Policy::create(m, &err, &st));
    EXPECT_EQ(st, dia::Status::kUnsupported);
    EXPECT_NE(err.find("does not support"), std::string::npos) << err;
    unsetenv("DIA_ISA");
    EXPECT_FALSE(dia::Policy::create(m, &err, &st, isa));
    EXPECT_EQ(st, dia::Status::kUnsupported);
  }
}

}  // namespace
