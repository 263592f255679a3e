#include "trainer/finetune/run_state.h"

#include <cstring>
#include <stdexcept>

#include "runtime/checkpoint/crc32.h"
#include "runtime/io/file_io.h"

namespace dia::finetune {

void ByteWriter::u64(uint64_t v) {
  for (int i = 0; i < 8; ++i) b_.push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void ByteWriter::f64(double v) {
  uint64_t u;
  std::memcpy(&u, &v, 8);
  u64(u);
}
void ByteWriter::str(const std::string& s) {
  u64(s.size());
  b_.insert(b_.end(), s.begin(), s.end());
}
void ByteWriter::f32s(const std::vector<float>& v) {
  u64(v.size());
  for (float x : v) {
    uint32_t u;
    std::memcpy(&u, &x, 4);
    for (int i = 0; i < 4; ++i) b_.push_back(static_cast<uint8_t>(u >> (8 * i)));
  }
}
void ByteWriter::f64s(const std::vector<double>& v) {
  u64(v.size());
  for (double x : v) f64(x);
}
void ByteWriter::rng(const PhiloxStream::State& s) {
  u64(s.seed);
  u64(s.stream);
  u64(s.block);
  u64(s.lane);
}
void ByteWriter::adam(const optim::AdamW::State& s) {
  i64(s.step);
  f32s(s.exp_avg);
  f32s(s.exp_avg_sq);
}
void ByteWriter::sched(const optim::CosineAnnealingWarmupRestarts::State& s) {
  i64(s.step_in_cycle);
  i64(s.cycle);
  i64(s.cur_cycle_steps);
  i64(s.last_epoch);
  f64(s.max_lr);
  f64(s.lr);
}

void ByteReader::need(size_t n) {
  if (b_.size() - pos_ < n) throw std::runtime_error("trainer state: truncated file");
}
uint64_t ByteReader::u64() {
  need(8);
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(b_[pos_ + i]) << (8 * i);
  pos_ += 8;
  return v;
}
double ByteReader::f64() {
  const uint64_t u = u64();
  double v;
  std::memcpy(&v, &u, 8);
  return v;
}
std::string ByteReader::str() {
  const uint64_t n = u64();
  need(n);
  std::string s(b_.begin() + pos_, b_.begin() + pos_ + n);
  pos_ += n;
  return s;
}
std::vector<float> ByteReader::f32s() {
  const uint64_t n = u64();
  if (n > (b_.size() - pos_) / 4) throw std::runtime_error("trainer state: truncated file");
  std::vector<float> v(n);
  for (auto& x : v) {
    uint32_t u = 0;
    for (int i = 0; i < 4; ++i) u |= static_cast<uint32_t>(b_[pos_ + i]) << (8 * i);
    std::memcpy(&x, &u, 4);
    pos_ += 4;
  }
  return v;
}
std::vector<double> ByteReader::f64s() {
  const uint64_t n = u64();
  if (n > (b_.size() - pos_) / 8) throw std::runtime_error("trainer state: truncated file");
  std::vector<double> v(n);
  for (auto& x : v) x = f64();
  return v;
}
PhiloxStream::State ByteReader::rng() {
  PhiloxStream::State s;
  s.seed = u64();
  s.stream = static_cast<uint32_t>(u64());
  s.block = u64();
  s.lane = static_cast<uint32_t>(u64());
  return s;
}
optim::AdamW::State ByteReader::adam() {
  optim::AdamW::State s;
  s.step = i64();
  s.exp_avg = f32s();
  s.exp_avg_sq = f32s();
  return s;
}
optim::CosineAnnealingWarmupRestarts::State ByteReader::sched() {
  optim::CosineAnnealingWarmupRestarts::State s;
  s.step_in_cycle = i64();
  s.cycle = i64();
  s.cur_cycle_steps = i64();
  s.last_epoch = i64();
  s.max_lr = f64();
  s.lr = f64();
  return s;
}

// The one atomic write and whole-file read of the project (runtime/io/file_io.h).
void write_file_atomic_bytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  io::write_file_atomic(path, bytes);
}

void write_text_atomic(const std::string& path, const std::string& text) {
  io::write_file_atomic(path, text);
}

std::vector<uint8_t> read_file_bytes(const std::string& path, uint64_t max_bytes) {
  return io::read_file(path, max_bytes);
}

namespace {
constexpr char kSumMagic[8] = {'D', 'I', 'A', '_', 'S', 'U', 'M', '1'};
constexpr size_t kTrailer = 8 + 8 + 4;
}  // namespace

std::vector<uint8_t> seal_state(std::vector<uint8_t> payload) {
  const uint64_t n = payload.size();
  payload.insert(payload.end(), kSumMagic, kSumMagic + 8);
  for (int i = 0; i < 8; ++i) payload.push_back(static_cast<uint8_t>(n >> (8 * i)));
  const uint32_t crc = checkpoint::detail::crc32(payload.data(), payload.size());
  for (int i = 0; i < 4; ++i) payload.push_back(static_cast<uint8_t>(crc >> (8 * i)));
  return payload;
}

std::vector<uint8_t> unseal_state(std::vector<uint8_t> b, const std::string& what) {
  const std::string p = "trainer state " + what + ": ";
  if (b.size() < kTrailer) throw std::runtime_error(p + "truncated file (" + std::to_string(b.size()) + " bytes)");
  const size_t t = b.size() - kTrailer;
  if (std::memcmp(b.data() + t, kSumMagic, 8) != 0)
    throw std::runtime_error(p + "no DIA_SUM1 checksum trailer (damaged, truncated, or written by an older "
                                 "dia without checksums; restart the run)");
  uint64_t n = 0;
  for (int i = 0; i < 8; ++i) n |= static_cast<uint64_t>(b[t + 8 + i]) << (8 * i);
  uint32_t stored = 0;
  for (int i = 0; i < 4; ++i) stored |= static_cast<uint32_t>(b[t + 16 + i]) << (8 * i);
  const uint32_t crc = checkpoint::detail::crc32(b.data(), t + 16);
  if (crc != stored)
    throw std::runtime_error(p + "checksum mismatch (the file is damaged; resume from an earlier "
                                 "checkpoint by editing checkpoint/latest, or restart the run)");
  if (n != t) throw std::runtime_error(p + "size field " + std::to_string(n) + " != payload " + std::to_string(t));
  b.resize(t);
  return b;
}

void write_state_file(const std::string& path, const std::vector<uint8_t>& payload) {
  write_file_atomic_bytes(path, seal_state(payload));
}

std::vector<uint8_t> read_state_file(const std::string& path) {
  return unseal_state(read_file_bytes(path), path);
}

}  // namespace dia::finetune
