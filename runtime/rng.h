// Counter-based random numbers: Philox4x32-10 (Salmon et al., "Parallel random numbers:
// as easy as 1, 2, 3", SC'11), and the standard normal draws built on it. Header-only and
// allocation-free so the act path, the trainer and tests share one stream definition; the
// layout every caller uses is documented in docs/RNG.md.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

namespace dia {

using PhiloxCounter = std::array<uint32_t, 4>;
using PhiloxKey = std::array<uint32_t, 2>;

// One Philox4x32-10 block: 10 rounds on (counter, key) -> four 32-bit words.
inline PhiloxCounter philox4x32_10(PhiloxCounter ctr, PhiloxKey key) {
  constexpr uint32_t kM0 = 0xD2511F53u, kM1 = 0xCD9E8D57u;
  constexpr uint32_t kW0 = 0x9E3779B9u, kW1 = 0xBB67AE85u;
  for (int round = 0; round < 10; ++round) {
    const uint64_t p0 = static_cast<uint64_t>(kM0) * ctr[0];
    const uint64_t p1 = static_cast<uint64_t>(kM1) * ctr[2];
    const uint32_t hi0 = static_cast<uint32_t>(p0 >> 32), lo0 = static_cast<uint32_t>(p0);
    const uint32_t hi1 = static_cast<uint32_t>(p1 >> 32), lo1 = static_cast<uint32_t>(p1);
    ctr = {hi1 ^ ctr[1] ^ key[0], lo1, hi0 ^ ctr[3] ^ key[1], lo0};
    key[0] += kW0;
    key[1] += kW1;
  }
  return ctr;
}

inline PhiloxKey philox_key(uint64_t seed) {
  return {static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32)};
}

// Uniform in (0, 1]: (u + 1) * 2^-32 in double, never 0 so log() is finite.
inline double philox_uniform_open0(uint32_t u) { return (static_cast<double>(u) + 1.0) * 0x1p-32; }
// Uniform in [0, 1).
inline double philox_uniform(uint32_t u) { return static_cast<double>(u) * 0x1p-32; }

// Two independent N(0,1) draws from one (u0, u1) pair by Box-Muller in double, rounded to
// float: z0 = r cos(2 pi v), z1 = r sin(2 pi v), r = sqrt(-2 ln u), u = (u0+1) 2^-32,
// v = u1 2^-32. A fixed amount of work (no rejection loop), as the act path requires.
inline void box_muller(uint32_t u0, uint32_t u1, float& z0, float& z1) {
  const double r = std::sqrt(-2.0 * std::log(philox_uniform_open0(u0)));
  const double a = 6.283185307179586476925286766559 * philox_uniform(u1);
  z0 = static_cast<float>(r * std::cos(a));
  z1 = static_cast<float>(r * std::sin(a));
}

// A stream of normals addressed by a 128-bit counter: block b of stream (s0, s1) is
// philox(ctr = {b_lo, b_hi, s0, s1}, key = seed) and yields 4 normals in the order
// box_muller(w0, w1) -> (n0, n1), box_muller(w2, w3) -> (n2, n3).
inline void philox_normal4(uint64_t seed, uint64_t block, uint32_t s0, uint32_t s1, float out[4]) {
  const PhiloxCounter w = philox4x32_10(
      {static_cast<uint32_t>(block), static_cast<uint32_t>(block >> 32), s0, s1}, philox_key(seed));
  box_muller(w[0], w[1], out[0], out[1]);
  box_muller(w[2], w[3], out[2], out[3]);
}

// A small sequential generator over the same blocks, for the trainer (shuffling,
// initialisation, BC noise). Its whole state is (seed, stream, position), so it saves and
// resumes exactly.
class PhiloxStream {
 public:
  PhiloxStream(uint64_t seed = 0, uint32_t stream = 0) : seed_(seed), stream_(stream) {}

  uint32_t next_u32() {
    if (lane_ == 4) refill();
    return words_[lane_++];
  }
  // Uniform in [0, 1).
  double uniform() { return philox_uniform(next_u32()); }
  // Uniform integer in [0, n) (n > 0), by multiply-shift; bias below 2^-32 n.
  uint32_t below(uint32_t n) {
    return static_cast<uint32_t>((static_cast<uint64_t>(next_u32()) * n) >> 32);
  }
  float normal() {
    const uint32_t a = next_u32(), b = next_u32();
    float z0, z1;
    box_muller(a, b, z0, z1);
    (void)z1;  // one normal per pair keeps the consumption rule simple to reproduce
    return z0;
  }

  struct State {
    uint64_t seed;
    uint32_t stream;
    uint64_t block;
    uint32_t lane;
  };
  State state() const { return {seed_, stream_, block_, lane_}; }
  void set_state(const State& s) {
    seed_ = s.seed;
    stream_ = s.stream;
    block_ = s.block;
    lane_ = 4;
    if (s.lane < 4 && s.block > 0) {
      block_ = s.block - 1;
      refill();
      lane_ = s.lane;
    }
  }

 private:
  void refill() {
    words_ = philox4x32_10({static_cast<uint32_t>(block_), static_cast<uint32_t>(block_ >> 32),
                            stream_, 0x5452u /* "TR": the trainer's streams */},
                           philox_key(seed_));
    ++block_;
    lane_ = 0;
  }
  uint64_t seed_;
  uint32_t stream_;
  uint64_t block_ = 0;  // next block to draw
  uint32_t lane_ = 4;   // 4 = no words buffered
  PhiloxCounter words_{};
};

}  // namespace dia
