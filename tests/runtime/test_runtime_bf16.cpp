// bf16 weights (issue 13 item 3, docs/RUNTIME.md "bf16 weights"): rounding, the identity
// each kernel path promises (runtime/kernels_bf16.h), determinism, closeness to float32,
// the converted checkpoint (round trip, same bits as the per-session mode), the C ABI's
// params layouts, and bad files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "dia.h"
#include "runtime/bf16.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "runtime/isa.h"
#include "runtime/kernels.h"
#include "runtime/kernels_bf16.h"
#include "runtime/policy.h"

namespace {

using dia::WeightFormat;
using dia::kernels::Isa;

uint32_t bits(float f) {
  uint32_t b;
  std::memcpy(&b, &f, sizeof b);
  return b;
}
float from_bits(uint32_t b) {
  float f;
  std::memcpy(&f, &b, sizeof f);
  return f;
}

// The paths whose bf16 kernels are emulated (kRows) and that this CPU runs.
std::vector<Isa> emulated_paths() {
  std::vector<Isa> v;
  for (Isa i : {Isa::kGeneric, Isa::kAvx2, Isa::kAvx512})
    if (dia::kernels::isa_supported(i)) v.push_back(i);
  return v;
}

// ---- rounding ---------------------------------------------------------------------------

TEST(Bf16Rounding, NearestEvenOnTheBitPattern) {
  // Exact values are unchanged.
  for (float f : {0.0f, -0.0f, 1.0f, -2.5f, 0.15625f, 65536.0f})
    EXPECT_EQ(bits(dia::bf16_round(f)), bits(f) & 0xFFFF0000u) << f;
  EXPECT_EQ(dia::bf16_from_float(1.0f), 0x3F80);
  // 1 + 2^-8 is halfway between 1 (mantissa even) and 1 + 2^-7: ties to even gives 1.
  EXPECT_EQ(dia::bf16_from_float(1.0f + 0x1p-8f), 0x3F80);
  // 1 + 3 * 2^-8 is halfway between 1 + 2^-7 (odd) and 1 + 2^-6 (even): up to the even one.
  EXPECT_EQ(dia::bf16_from_float(1.0f + 3 * 0x1p-8f), 0x3F82);
  // Just above / below a tie go to the nearer value.
  EXPECT_EQ(dia::bf16_from_float(from_bits(0x3F808001u)), 0x3F81);
  EXPECT_EQ(dia::bf16_from_float(from_bits(0x3F807FFFu)), 0x3F80);
  EXPECT_EQ(dia::bf16_from_float(-(1.0f + 3 * 0x1p-8f)), 0xBF82);
  // A carry through the mantissa bumps the exponent: 1.99999 -> 2.
  EXPECT_EQ(dia::bf16_from_float(from_bits(0x3FFFFFFFu)), 0x4000);
  // Subnormals round like any other value (no flush): 0x00008000 is a tie to even 0.
  EXPECT_EQ(dia::bf16_from_float(from_bits(0x00008000u)), 0x0000);
  EXPECT_EQ(dia::bf16_from_float(from_bits(0x00018000u)), 0x0002);
  EXPECT_EQ(dia::bf16_from_float(from_bits(0x00010001u)), 0x0001);
  // Overflow: the largest float is more than half a bf16 ulp past the largest bf16 -> Inf.
  EXPECT_EQ(dia::bf16_from_float(std::numeric_limits<float>::max()), 0x7F80);
  EXPECT_EQ(dia::bf16_from_float(from_bits(0x7F7F7FFFu)), 0x7F7F);  // below the tie: stays finite
  EXPECT_EQ(dia::bf16_from_float(std::numeric_limits<float>::infinity()), 0x7F80);
  EXPECT_EQ(dia::bf16_from_float(-std::numeric_limits<float>::infinity()), 0xFF80);
  // NaN stays NaN (quiet), whatever its payload, also one whose upper half looks like Inf.
  for (uint32_t nan : {0x7FC00000u, 0x7F800001u, 0xFF800001u, 0x7FFFFFFFu}) {
    const uint16_t h = dia::bf16_from_float(from_bits(nan));
    EXPECT_TRUE(std::isnan(dia::bf16_to_float(h))) << std::hex << nan;
    EXPECT_EQ(h & 0x8000u, (nan >> 16) & 0x8000u);
    EXPECT_NE(h & 0x0040u, 0u);
  }
  // Widening is exact and a round trip of every bf16 pattern is the identity.
  for (uint32_t h = 0; h < 0x10000u; ++h) {
    const float f = dia::bf16_to_float(static_cast<uint16_t>(h));
    EXPECT_EQ(bits(f), h << 16);
    if (!std::isnan(f)) {
      ASSERT_EQ(dia::bf16_from_float(f), h);
    }
    ASSERT_TRUE(dia::is_bf16_exact(f));
  }
  EXPECT_FALSE(dia::is_bf16_exact(1.0f + 0x1p-10f));
}

// Against the definition: the nearest bf16 by value, ties to the even pattern.
TEST(Bf16Rounding, MatchesNearestByValueOnRandomFloats) {
  std::mt19937 rng(5);
  for (int i = 0; i < 200000; ++i) {
    const uint32_t u = rng();
    const float f = from_bits(u);
    if (!std::isfinite(f)) continue;
    // Sign-magnitude: dropping the low half truncates toward zero, +1 steps away from it.
    const uint32_t low = u & 0xFFFFu, t = u >> 16;
    const uint32_t want = low < 0x8000u ? t : low > 0x8000u ? t + 1 : t + (t & 1u);
    ASSERT_EQ(dia::bf16_from_float(f), static_cast<uint16_t>(want)) << std::hex << u;
    // ... which is the nearer of the two neighbours by value (when both are finite).
    const float lo = from_bits(t << 16), hi = from_bits((t + 1) << 16);
    if (std::isfinite(hi) && low != 0x8000u) {
      const bool nearer_lo = std::fabs(double(f) - double(lo)) < std::fabs(double(hi) - double(f));
      ASSERT_EQ(want == t, nearer_lo) << std::hex << u;
    }
  }
}

// ---- kernels ----------------------------------------------------------------------------

struct LinearCase {
  int in, out;
  size_t n;
};

dia::LinearWeights random_linear(int in, int out, uint32_t seed, bool round_to_bf16) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-0.3f, 0.3f);
  dia::LinearWeights w;
  w.in = in;
  w.out = out;
  w.weight.resize(static_cast<size_t>(in) * out);
  w.bias.resize(static_cast<size_t>(out));
  for (float& v : w.weight) v = round_to_bf16 ? dia::bf16_round(u(rng)) : u(rng);
  for (float& v : w.bias) v = u(rng);
  return w;
}

std::vector<float> random_x(size_t n, int in, size_t ld, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> x(n * ld + 64, 0.0f);
  for (size_t j = 0; j < n; ++j)
    for (int k = 0; k < in; ++k) x[j * ld + static_cast<size_t>(k)] = g(rng);
  return x;
}

// Runs one Linear (with the bias as init_shared and a per-sample init) and returns n x out.
std::vector<float> run_linear(const dia::kernels::PackedLinear& p, size_t n, const float* x,
                              size_t ldx, const std::vector<float>& init) {
  const size_t ldy = static_cast<size_t>(p.out_pad);
  dia::kernels::AlignedFloats y(n * ldy), in0(n * ldy);
  for (size_t i = 0; i < n * ldy && i < init.size(); ++i) in0[i] = init[i];
  dia::kernels::linear(p, n, x, ldx, y.data(), ldy, p.bias.data(), in0.data(), ldy);
  std::vector<float> out(n * static_cast<size_t>(p.out));
  for (size_t j = 0; j < n; ++j)
    for (int r = 0; r < p.out; ++r) out[j * p.out + r] = y[j * ldy + r];
  return out;
}

const LinearCase kCases[] = {{1, 5, 1},   {7, 33, 1},   {33, 64, 3},  {100, 40, 13},
                             {64, 96, 1}, {513, 70, 2}, {16, 128, 25}};

// generic, avx2 and avx512 with bf16 weights == the float32 kernel of the generic path on
// the bf16-rounded weights, bit for bit (runtime/kernels_bf16.h).
TEST(Bf16Kernels, EmulatedPathsEqualFp32OnRoundedWeights) {
  const auto& generic = dia::kernels::kernel_set(Isa::kGeneric);
  for (const LinearCase& c : kCases) {
    const dia::LinearWeights w = random_linear(c.in, c.out, 11u + c.in, false);
    dia::LinearWeights wr = w;
    for (float& v : wr.weight) v = dia::bf16_round(v);
    const size_t ldx = dia::kernels::round_up(static_cast<size_t>(c.in), 16) + 16;
    const std::vector<float> x = random_x(c.n, c.in, ldx, 3u + c.out);
    const std::vector<float> init = random_x(c.n, 256, 256, 9);
    const auto ref_p = dia::kernels::pack_linear(generic, wr, 0, c.in, true);
    // The init buffer is laid out with the reference's out_pad; every path's out_pad differs,
    // so build each path's init from the same per-row values.
    auto init_for = [&](int out_pad) {
      std::vector<float> v(c.n * static_cast<size_t>(out_pad), 0.0f);
      for (size_t j = 0; j < c.n; ++j)
        for (int r = 0; r < c.out; ++r) v[j * out_pad + r] = init[j * 256 + static_cast<size_t>(r)];
      return v;
    };
    const std::vector<float> want = run_linear(ref_p, c.n, x.data(), ldx, init_for(ref_p.out_pad));
    for (Isa isa : emulated_paths()) {
      const auto& ks = dia::kernels::kernel_set(isa);
      ASSERT_EQ(ks.bf16_layout, dia::kernels::Bf16Layout::kRows);
      const auto p = dia::kernels::pack_linear_bf16(ks, w, 0, c.in, true);
      const std::vector<float> got = run_linear(p, c.n, x.data(), ldx, init_for(p.out_pad));
      ASSERT_EQ(got.size(), want.size());
      for (size_t i = 0; i < got.size(); ++i)
        ASSERT_EQ(bits(got[i]), bits(want[i]))
            << dia::kernels::isa_name(isa) << " in " << c.in << " out " << c.out << " n " << c.n
            << " element " << i;
    }
  }
}

// avx512bf16: each output element equals the scalar model of VDPBF16PS (dpbf16_reference),
// bit for bit, for every batch size and position; and it is within the derived bound of
// the exact product with float32 activations.
TEST(Bf16Kernels, Avx512Bf16MatchesTheInstructionModel) {
  if (!dia::kernels::isa_supported(Isa::kAvx512Bf16)) GTEST_SKIP() << "no AVX512_BF16 on this CPU";
  const auto& ks = dia::kernels::kernel_set(Isa::kAvx512Bf16);
  ASSERT_EQ(ks.bf16_layout, dia::kernels::Bf16Layout::kPairs);
  for (const LinearCase& c : kCases) {
    const dia::LinearWeights w = random_linear(c.in, c.out, 21u + c.in, false);
    const size_t ldx = dia::kernels::round_up(static_cast<size_t>(c.in), 16) + 16;
    std::vector<float> x = random_x(c.n, c.in, ldx, 5u + c.out);
    // A few subnormal and tiny inputs: the instruction treats subnormals as zero.
    if (c.in > 3) {
      x[1] = 1e-39f;
      x[2] = -3e-40f;
      x[3] = 1.2e-38f;
    }
    const auto p = dia::kernels::pack_linear_bf16(ks, w, 0, c.in, true);
    const std::vector<float> got = run_linear(p, c.n, x.data(), ldx, {});
    for (size_t j = 0; j < c.n; ++j)
      for (int r = 0; r < c.out; ++r) {
        std::vector<float> wr(static_cast<size_t>(c.in));
        double exact = w.bias[static_cast<size_t>(r)], mag = std::fabs(exact);
        for (int k = 0; k < c.in; ++k) {
          const float wv = w.weight[static_cast<size_t>(r) * c.in + k];
          wr[static_cast<size_t>(k)] = dia::bf16_round(wv);
          exact += double(wv) * x[j * ldx + k];
          mag += std::fabs(double(wv) * x[j * ldx + k]);
        }
        const float want = dia::kernels::dpbf16_reference(wr.data(), x.data() + j * ldx, c.in,
                                                          w.bias[static_cast<size_t>(r)]);
        const float g = got[j * c.out + r];
        ASSERT_EQ(bits(g), bits(want))
            << "in " << c.in << " out " << c.out << " n " << c.n << " sample " << j << " row " << r
            << ": " << g << " vs " << want;
        // |w~ x~ - w x| <= (2u + u^2) |w x| per product (u = 2^-8, bf16's unit roundoff:
        // 8 significant bits; both sides rounded),
        // plus the float32 accumulation's in * 2^-24 per |partial sum| (bounded by mag),
        // plus the flushed subnormals (< 2^-126 each).
        const double bound = (2 * 0x1p-8 + 0x1p-16 + (c.in + 2) * 0x1p-24) * mag + 1e-30;
        ASSERT_LE(std::fabs(double(g) - exact), bound) << "row " << r;
      }
  }
}

// One Linear on an emulated path: |y_bf16 - y_fp32| <= (u + in * 2^-23) * sum |w x| with
// u = 2^-8 (bf16's unit roundoff), the rounding bound per weight, plus both accumulations'
// float32 error.
TEST(Bf16Kernels, EmulatedErrorWithinTheDerivedBound) {
  const auto& ks = dia::kernels::kernel_set(
      dia::kernels::best_isa() == Isa::kAvx512Bf16 ? Isa::kAvx512 : dia::kernels::best_isa());
  for (const LinearCase& c : kCases) {
    const dia::LinearWeights w = random_linear(c.in, c.out, 31u + c.in, false);
    const size_t ldx = dia::kernels::round_up(static_cast<size_t>(c.in), 16) + 16;
    const std::vector<float> x = random_x(c.n, c.in, ldx, 7u + c.out);
    const auto p32 = dia::kernels::pack_linear(ks, w, 0, c.in, true);
    const auto p16 = dia::kernels::pack_linear_bf16(ks, w, 0, c.in, true);
    const std::vector<float> a = run_linear(p32, c.n, x.data(), ldx, {});
    const std::vector<float> b = run_linear(p16, c.n, x.data(), ldx, {});
    for (size_t j = 0; j < c.n; ++j)
      for (int r = 0; r < c.out; ++r) {
        double mag = std::fabs(w.bias[static_cast<size_t>(r)]);
        for (int k = 0; k < c.in; ++k)
          mag += std::fabs(double(w.weight[static_cast<size_t>(r) * c.in + k]) * x[j * ldx + k]);
        const double bound = (0x1p-8 + (c.in + 2) * 0x1p-23) * mag;
        ASSERT_LE(std::fabs(double(a[j * c.out + r]) - double(b[j * c.out + r])), bound);
      }
  }
}

// ---- whole policies ---------------------------------------------------------------------

dia::PolicyModel tiny_model(uint64_t seed, bool cond_mlp_and_norms = false) {
  auto spec = dia::checkpoint::preset_spec("avoid");
  spec->mlp_dims = {96, 96, 96};  // small and not a multiple of every panel height
  spec->time_dim = 8;
  spec->obs_dim = 5;  // odd widths: the k-pair padding of the first layer's columns
  dia::PolicyModel m = dia::checkpoint::make_random_model(*spec, seed);
  if (cond_mlp_and_norms) {
    // DPPO's LayerNorm: one per hidden Linear slot of the residual MLP (two per block).
    for (dia::DiffusionMlpWeights* a : {&m.actor_pretrained, &m.actor_finetuned}) {
      a->mlp.layer_norms.clear();
      for (int i = 0; i < 2; ++i) {
        dia::LayerNormWeights ln;
        ln.weight.assign(96, 1.1f);
        ln.bias.assign(96, 0.05f);
        a->mlp.layer_norms.push_back(ln);
      }
    }
  }
  return m;
}

std::vector<float> observations(const dia::Policy& p, size_t count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> o(count * static_cast<size_t>(p.obs_size()));
  for (float& v : o) v = u(rng);
  return o;
}

// n calls of act (or one act_batch of n) with a fresh session of `weights`.
std::vector<float> act_all(const dia::Policy& p, WeightFormat weights,
                           const std::vector<float>& obs, size_t n, bool batch,
                           bool deterministic = false, int threads = 1) {
  dia::SessionOptions o;
  o.seed = 77;
  o.deterministic = deterministic;
  o.max_batch = static_cast<int>(batch ? n : 1);
  o.threads = threads;
  o.weights = weights;
  dia::Session s(p, o);
  const size_t A = static_cast<size_t>(p.action_size()), O = static_cast<size_t>(p.obs_size());
  std::vector<float> out(n * A);
  if (batch) {
    EXPECT_EQ(s.act_batch(n, obs.data(), out.data(), nullptr), dia::Status::kOk);
  } else {
    for (size_t i = 0; i < n; ++i)
      EXPECT_EQ(s.act(obs.data() + i * O, out.data() + i * A), dia::Status::kOk);
  }
  return out;
}

void expect_same_bits(const std::vector<float>& a, const std::vector<float>& b, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (size_t i = 0; i < a.size(); ++i) ASSERT_EQ(bits(a[i]), bits(b[i])) << what << " at " << i;
}

std::unique_ptr<dia::Policy> make_policy(const dia::PolicyModel& m, Isa isa) {
  std::string err;
  dia::Status st;
  auto p = dia::Policy::create(m, &err, &st, isa);
  EXPECT_TRUE(p) << err;
  return p;
}

// On generic, avx2 and avx512: bf16 actions are the same bits on every path, and the same
// bits as float32 sessions of the converted (bf16-rounded) model.
TEST(Bf16Policy, EmulatedPathsAgreeAndEqualFp32OnTheConvertedModel) {
  for (bool extra : {false, true}) {
    const dia::PolicyModel m = tiny_model(3, extra);
    dia::PolicyModel conv = m;
    std::string err;
    ASSERT_TRUE(dia::checkpoint::convert_to_bf16(&conv, &err)) << err;
    auto ref = make_policy(m, Isa::kGeneric);
    const std::vector<float> obs = observations(*ref, 6, 1);
    const std::vector<float> want = act_all(*ref, WeightFormat::kBf16, obs, 6, true);
    for (Isa isa : emulated_paths()) {
      auto p = make_policy(m, isa);
      auto pc = make_policy(conv, isa);
      expect_same_bits(act_all(*p, WeightFormat::kBf16, obs, 6, true), want, "bf16 batch");
      expect_same_bits(act_all(*p, WeightFormat::kBf16, obs, 6, false), want, "bf16 single");
      expect_same_bits(act_all(*pc, WeightFormat::kCheckpoint, obs, 6, true), want, "converted");
      expect_same_bits(act_all(*pc, WeightFormat::kFp32, obs, 6, true), want, "converted widened");
    }
  }
}

// Every path, avx512bf16 included: deterministic for a seed, batch == sequential calls, the
// batch split and the anytime act give the same bits, and the converted checkpoint in its
// own mode equals the per-session bf16 mode.
TEST(Bf16Policy, DeterministicBatchSplitAnytimeAndConvertedOnEveryPath) {
  const dia::PolicyModel m = tiny_model(4);
  dia::PolicyModel conv = m;
  ASSERT_TRUE(dia::checkpoint::convert_to_bf16(&conv, nullptr));
  std::vector<Isa> paths = emulated_paths();
  if (dia::kernels::isa_supported(Isa::kAvx512Bf16)) paths.push_back(Isa::kAvx512Bf16);
  for (Isa isa : paths) {
    SCOPED_TRACE(dia::kernels::isa_name(isa));
    auto p = make_policy(m, isa);
    auto pc = make_policy(conv, isa);
    const std::vector<float> obs = observations(*p, 7, 2);
    const std::vector<float> a = act_all(*p, WeightFormat::kBf16, obs, 7, false);
    expect_same_bits(act_all(*p, WeightFormat::kBf16, obs, 7, false), a, "repeat");
    expect_same_bits(act_all(*p, WeightFormat::kBf16, obs, 7, true), a, "batch");
    expect_same_bits(act_all(*p, WeightFormat::kBf16, obs, 7, true, false, 3), a, "split");
    expect_same_bits(act_all(*pc, WeightFormat::kCheckpoint, obs, 7, true), a, "converted");
    // The bf16 session really is a different computation from the float32 one.
    const std::vector<float> f = act_all(*p, WeightFormat::kFp32, obs, 7, false);
    bool differs = false;
    for (size_t i = 0; i < a.size(); ++i) differs |= bits(a[i]) != bits(f[i]);
    EXPECT_TRUE(differs);
    // Anytime: begin / step(3) ... / end == act, in bf16 mode.
    dia::SessionOptions o;
    o.seed = 77;
    o.deterministic = false;
    o.weights = WeightFormat::kBf16;
    dia::Session s(*p, o);
    EXPECT_TRUE(s.weights_bf16());
    const size_t A = static_cast<size_t>(p->action_size()), O = static_cast<size_t>(p->obs_size());
    std::vector<float> out(A);
    for (size_t i = 0; i < 7; ++i) {
      ASSERT_EQ(s.act_begin(obs.data() + i * O), dia::Status::kOk);
      bool done = false;
      while (!done) ASSERT_EQ(s.act_step(3, &done), dia::Status::kOk);
      ASSERT_EQ(s.act_end(out.data(), nullptr), dia::Status::kOk);
      for (size_t e = 0; e < A; ++e) ASSERT_EQ(bits(out[e]), bits(a[i * A + e])) << "anytime " << i;
    }
  }
}

// bf16 actions stay close to float32 ones. The bound: one Linear moves by at most
// u = 2^-9 (2u on avx512bf16) of sum |w x| (tests above); through the Avoid-sized network
// that relative perturbation is amplified by the layers' gains and by the K = 20 steps. We
// do not have a tight analytic constant for the chain, so the test pins the measured
// regime: deterministic sampling, normalised units, max over 64 observations below 0.05
// (bench/runtime/bench_bf16 measures 10k observations: docs/RUNTIME.md), and RMS below
// 0.01; a broken kernel (wrong layout, lost pair, wrong rounding) gives errors of order 1.
TEST(Bf16Policy, ActionsCloseToFp32) {
  auto spec = dia::checkpoint::preset_spec("avoid");
  const dia::PolicyModel m = dia::checkpoint::make_random_model(*spec, 8);
  std::vector<Isa> paths = {dia::kernels::isa_supported(Isa::kAvx512) ? Isa::kAvx512
                                                                      : Isa::kGeneric};
  if (dia::kernels::isa_supported(Isa::kAvx512Bf16)) paths.push_back(Isa::kAvx512Bf16);
  for (Isa isa : paths) {
    SCOPED_TRACE(dia::kernels::isa_name(isa));
    auto p = make_policy(m, isa);
    const std::vector<float> obs = observations(*p, 64, 3);
    const std::vector<float> a = act_all(*p, WeightFormat::kFp32, obs, 64, true, true);
    const std::vector<float> b = act_all(*p, WeightFormat::kBf16, obs, 64, true, true);
    double mx = 0, sq = 0;
    for (size_t i = 0; i < a.size(); ++i) {
      const double d = std::fabs(double(a[i]) - double(b[i]));
      mx = std::max(mx, d);
      sq += d * d;
    }
    const double rms = std::sqrt(sq / double(a.size()));
    std::printf("[%s] bf16 vs fp32 over 64 obs: max %.3g, rms %.3g\n", dia::kernels::isa_name(isa),
                mx, rms);
    EXPECT_GT(mx, 0.0);
    EXPECT_LT(mx, 0.05);
    EXPECT_LT(rms, 0.01);
  }
}

// ---- checkpoint ---------------------------------------------------------------------------

TEST(Bf16Checkpoint, ConvertRoundTrip) {
  const dia::PolicyModel m = tiny_model(5);
  EXPECT_EQ(dia::checkpoint::required_schema_version(m), 1u);
  dia::PolicyModel conv = m;
  std::string err;
  ASSERT_TRUE(dia::checkpoint::convert_to_bf16(&conv, &err)) << err;
  EXPECT_TRUE(dia::checkpoint::actor_weights_bf16(conv));
  EXPECT_EQ(dia::checkpoint::required_schema_version(conv), 3u);
  // Only the actors' mlp layers changed; the time embedding stays float32.
  EXPECT_FALSE(conv.actor_pretrained.time_fc1.bf16);
  EXPECT_EQ(conv.actor_pretrained.time_fc1.weight, m.actor_pretrained.time_fc1.weight);
  EXPECT_EQ(conv.actor_pretrained.mlp.layers[1].bias, m.actor_pretrained.mlp.layers[1].bias);
  for (size_t i = 0; i < m.actor_pretrained.mlp.layers[0].weight.size(); ++i)
    ASSERT_EQ(conv.actor_pretrained.mlp.layers[0].weight[i],
              dia::bf16_round(m.actor_pretrained.mlp.layers[0].weight[i]));
  // Converting twice changes nothing.
  dia::PolicyModel again = conv;
  ASSERT_TRUE(dia::checkpoint::convert_to_bf16(&again, &err)) << err;
  std::string where;
  EXPECT_TRUE(dia::checkpoint::models_equal(again, conv, &where)) << where;
  // Bytes out and in: the same model, schema version 3, about half the actor bytes.
  const std::vector<uint8_t> b32 = dia::checkpoint::serialize(m);
  const std::vector<uint8_t> b16 = dia::checkpoint::serialize(conv);
  EXPECT_LT(b16.size(), b32.size() * 6 / 10);
  dia::PolicyModel back;
  ASSERT_TRUE(dia::checkpoint::parse(b16.data(), b16.size(), &back, &err)) << err;
  EXPECT_EQ(back.schema_version, 3u);
  conv.schema_version = 3;
  EXPECT_TRUE(dia::checkpoint::models_equal(back, conv, &where)) << where;
  // A float32 file still reads as before and is written with its old version.
  dia::PolicyModel back32;
  ASSERT_TRUE(dia::checkpoint::parse(b32.data(), b32.size(), &back32, &err)) << err;
  EXPECT_EQ(back32.schema_version, 1u);
  EXPECT_FALSE(dia::checkpoint::actor_weights_bf16(back32));
}

TEST(Bf16Checkpoint, BadModelsAndFilesAreRefused) {
  const dia::PolicyModel m = tiny_model(6);
  dia::PolicyModel conv = m;
  ASSERT_TRUE(dia::checkpoint::convert_to_bf16(&conv, nullptr));
  std::string err;
  // A truncated bf16 vector in a file: the validator names the field and both sizes.
  {
    dia::PolicyModel bad = conv;
    bad.actor_finetuned.mlp.layers[2].weight.resize(
        bad.actor_finetuned.mlp.layers[2].weight.size() - 3);
    const auto bytes = dia::checkpoint::detail::serialize_unchecked(bad);
    dia::PolicyModel out;
    EXPECT_EQ(dia::checkpoint::parse_with_status(bytes.data(), bytes.size(), &out, &err),
              dia::Status::kBadCheckpoint);
    EXPECT_NE(err.find("actor_finetuned.mlp.layers[2].weight_bf16: expected"), std::string::npos)
        << err;
  }
  // Mixed formats in the actors, bf16 in the time embedding or a critic, a non-bf16 value
  // marked bf16: refused by validate (and so by serialize and by the loader).
  {
    dia::PolicyModel bad = conv;
    bad.actor_finetuned.mlp.layers[1].bf16 = false;
    EXPECT_FALSE(dia::checkpoint::validate(bad, &err));
    EXPECT_NE(err.find("bf16 all or none"), std::string::npos) << err;
    const auto bytes = dia::checkpoint::detail::serialize_unchecked(bad);
    dia::PolicyModel out;
    EXPECT_FALSE(dia::checkpoint::parse(bytes.data(), bytes.size(), &out, &err));
  }
  {
    dia::PolicyModel bad = conv;
    bad.actor_pretrained.time_fc1.bf16 = true;
    for (float& w : bad.actor_pretrained.time_fc1.weight) w = dia::bf16_round(w);
    EXPECT_FALSE(dia::checkpoint::validate(bad, &err));
    EXPECT_NE(err.find("time_fc1.weight_bf16"), std::string::npos) << err;
  }
  {
    dia::PolicyModel bad = conv;
    float& w5 = bad.actor_pretrained.mlp.layers[0].weight[5];
    w5 = from_bits(bits(w5) | 1u);  // one low bit set: no longer a bf16
    EXPECT_FALSE(dia::checkpoint::validate(bad, &err));
    EXPECT_NE(err.find("layers[0].weight_bf16[5]"), std::string::npos) << err;
    EXPECT_NE(err.find("not a bf16 value"), std::string::npos) << err;
    EXPECT_THROW(dia::checkpoint::serialize(bad), std::invalid_argument);
  }
  // NaN / Inf weights: convert refuses with the validator's message and leaves the model.
  for (float v :
       {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    dia::PolicyModel bad = m;
    bad.actor_pretrained.mlp.layers[1].weight[7] = v;
    const dia::PolicyModel before = bad;
    EXPECT_FALSE(dia::checkpoint::convert_to_bf16(&bad, &err));
    EXPECT_NE(err.find("actor_pretrained.mlp.layers[1].weight[7]: not finite"), std::string::npos)
        << err;
    EXPECT_FALSE(bad.actor_pretrained.mlp.layers[1].bf16);
    std::string where;
    EXPECT_TRUE(dia::checkpoint::models_equal(bad, before, &where)) << where;
  }
  // Nothing within the magnitude bound rounds past it: the bf16 below 1e15 is 9.98e14 and
  // the midpoint to the next one (1.0028e15) is above 1e15.
  EXPECT_LE(dia::bf16_round(dia::checkpoint::Limits::kMaxMagnitude),
            dia::checkpoint::Limits::kMaxMagnitude);
}

// ---- C ABI --------------------------------------------------------------------------------

class Bf16CAbi : public ::testing::Test {
 protected:
  void SetUp() override {
    bytes_ = dia::checkpoint::serialize(tiny_model(9));
    ASSERT_EQ(dia_policy_load_buffer(bytes_.data(), bytes_.size(), &policy_), DIA_OK);
  }
  void TearDown() override { dia_policy_free(policy_); }
  std::vector<float> act(const dia_session_params* params, dia_status* st) {
    dia_session* s = nullptr;
    *st = dia_session_create(policy_, params, &s);
    if (*st != DIA_OK) return {};
    std::vector<float> obs(5, 0.25f), out(8);
    EXPECT_EQ(dia_policy_act(s, obs.data(), obs.size(), out.data(), out.size()), DIA_OK);
    dia_session_free(s);
    return out;
  }
  std::vector<uint8_t> bytes_;
  dia_policy* policy_ = nullptr;
};

TEST_F(Bf16CAbi, WeightsFieldAndOldLayouts) {
  EXPECT_EQ(DIA_VERSION_MINOR, 4);
  dia_session_params p = dia_session_default_params();
  EXPECT_EQ(p.weights, DIA_WEIGHTS_CHECKPOINT);
  EXPECT_EQ(p.struct_size, sizeof p);
  dia_status st;
  const std::vector<float> def = act(&p, &st);
  ASSERT_EQ(st, DIA_OK);
  p.weights = DIA_WEIGHTS_FP32;
  const std::vector<float> f32 = act(&p, &st);
  ASSERT_EQ(st, DIA_OK);
  expect_same_bits(f32, def, "float32 file: checkpoint mode is float32");
  p.weights = DIA_WEIGHTS_BF16;
  const std::vector<float> b16 = act(&p, &st);
  ASSERT_EQ(st, DIA_OK);
  bool differs = false;
  for (size_t i = 0; i < b16.size(); ++i) differs |= bits(b16[i]) != bits(def[i]);
  EXPECT_TRUE(differs);
  p.weights = 3;
  EXPECT_TRUE(act(&p, &st).empty());
  EXPECT_EQ(st, DIA_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(dia_last_error_message()).find("weights is 3"), std::string::npos);
  // The struct kept 0.3's size (weights is in its old tail padding), so a 0.3 program's
  // variable still holds what dia_session_default_params() returns, and that zero-fills
  // the padding: weights = 0, the checkpoint's float32.
#if UINTPTR_MAX == 0xFFFFFFFFFFFFFFFFu
  EXPECT_EQ(sizeof(dia_session_params), 32u);
  EXPECT_EQ(offsetof(dia_session_params, weights), 28u);
#endif
  {
    dia_session_params z;
    std::memset(&z, 0xA5, sizeof z);
    z = dia_session_default_params();
    unsigned char raw[sizeof z];
    std::memcpy(raw, &z, sizeof z);
    for (size_t i = offsetof(dia_session_params, weights); i < sizeof z; ++i)
      EXPECT_EQ(raw[i], 0) << i;
  }
  // A 0.2 program (struct_size = offsetof(threads), a heap block of exactly that size so
  // ASan would see an over-read): float32 from the checkpoint.
  const size_t v02 = offsetof(dia_session_params, threads);
  auto* old = static_cast<unsigned char*>(std::malloc(v02));
  ASSERT_NE(old, nullptr);
  dia_session_params d = dia_session_default_params();
  std::memcpy(old, &d, v02);
  auto* op = reinterpret_cast<dia_session_params*>(old);
  op->struct_size = v02;
  const std::vector<float> o2 = act(op, &st);
  std::free(old);
  ASSERT_EQ(st, DIA_OK);
  expect_same_bits(o2, def, "0.2 layout");
  // Any other size between the layouts is refused.
  dia_session_params q = dia_session_default_params();
  q.struct_size = v02 + 2;
  EXPECT_TRUE(act(&q, &st).empty());
  EXPECT_EQ(st, DIA_ERR_SIZE_MISMATCH);
}

// A converted file through the ABI: the default (checkpoint) mode runs bf16 and equals the
// float32 file's DIA_WEIGHTS_BF16 session; DIA_WEIGHTS_FP32 widens.
TEST_F(Bf16CAbi, ConvertedFileDefaultsToBf16) {
  dia::PolicyModel conv = tiny_model(9);
  ASSERT_TRUE(dia::checkpoint::convert_to_bf16(&conv, nullptr));
  const std::vector<uint8_t> b = dia::checkpoint::serialize(conv);
  dia_policy* pc = nullptr;
  ASSERT_EQ(dia_policy_load_buffer(b.data(), b.size(), &pc), DIA_OK);
  dia_policy_info info;
  info.struct_size = sizeof info;
  ASSERT_EQ(dia_policy_get_info(pc, &info), DIA_OK);
  EXPECT_EQ(info.schema_version, 3u);
  dia_session_params p = dia_session_default_params();
  p.weights = DIA_WEIGHTS_BF16;
  dia_status st;
  const std::vector<float> want = act(&p, &st);
  ASSERT_EQ(st, DIA_OK);
  dia_policy* keep = policy_;
  policy_ = pc;
  p.weights = DIA_WEIGHTS_CHECKPOINT;
  const std::vector<float> got = act(&p, &st);
  ASSERT_EQ(st, DIA_OK);
  policy_ = keep;
  dia_policy_free(pc);
  expect_same_bits(got, want, "converted file");
}

}  // namespace
