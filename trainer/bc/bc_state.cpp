#include "trainer/bc/bc_state.h"

#include <stdexcept>

#include "trainer/finetune/run_state.h"

namespace dia::bc {
namespace {
constexpr uint64_t kMagic = 0x3143425f414944ull;  // "DIA_BC1"
}

std::vector<uint8_t> encode_bc_state(const BcState& s) {
  finetune::ByteWriter w;
  w.u64(kMagic);
  w.i64(s.epoch);
  w.i64(s.cnt_batch);
  w.rng(s.shuffle_rng);
  w.rng(s.noise_rng);
  w.f32s(s.weights);
  w.adam(s.adam);
  w.f32s(s.ema_shadow);
  w.sched(s.sched);
  w.f64s(s.rows);
  return w.bytes();
}

BcState decode_bc_state(const std::vector<uint8_t>& bytes) {
  finetune::ByteReader r(bytes);
  if (r.u64() != kMagic) throw std::runtime_error("BC state: bad magic (not a DIA_BC1 state file)");
  BcState s;
  s.epoch = r.i64();
  s.cnt_batch = r.i64();
  s.shuffle_rng = r.rng();
  s.noise_rng = r.rng();
  s.weights = r.f32s();
  s.adam = r.adam();
  s.ema_shadow = r.f32s();
  s.sched = r.sched();
  s.rows = r.f64s();
  if (!r.at_end()) throw std::runtime_error("BC state: trailing bytes");
  if (s.epoch < 0 || s.cnt_batch < 0 || s.rows.size() != static_cast<size_t>(s.epoch) * 4)
    throw std::runtime_error("BC state: epoch count and metrics rows disagree");
  return s;
}

std::string bc_state_file(int64_t epoch) { return "bc_state_" + std::to_string(epoch) + ".bin"; }

}  // namespace dia::bc
