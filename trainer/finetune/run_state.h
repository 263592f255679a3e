// The trainer state saved beside each checkpoint so that `dia finetune --resume` continues
// exactly (issue 5, section 4): a small tagged binary format (little-endian, every field
// length-prefixed) and the trainer's names for the atomic file write and whole-file read
// of runtime/io/file_io.h (the one implementation, shared with checkpoints).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "runtime/rng.h"
#include "trainer/optim/adamw.h"
#include "trainer/optim/scheduler.h"

namespace dia::finetune {

class ByteWriter {
 public:
  void u64(uint64_t v);
  void i64(int64_t v) { u64(static_cast<uint64_t>(v)); }
  void f64(double v);
  void str(const std::string& s);
  void f32s(const std::vector<float>& v);
  void f64s(const std::vector<double>& v);
  void rng(const PhiloxStream::State& s);
  void adam(const optim::AdamW::State& s);
  void sched(const optim::CosineAnnealingWarmupRestarts::State& s);
  const std::vector<uint8_t>& bytes() const { return b_; }

 private:
  std::vector<uint8_t> b_;
};

// Throws std::runtime_error("trainer state: truncated ...") on malformed input.
class ByteReader {
 public:
  explicit ByteReader(std::vector<uint8_t> b) : b_(std::move(b)) {}
  uint64_t u64();
  int64_t i64() { return static_cast<int64_t>(u64()); }
  double f64();
  std::string str();
  std::vector<float> f32s();
  std::vector<double> f64s();
  PhiloxStream::State rng();
  optim::AdamW::State adam();
  optim::CosineAnnealingWarmupRestarts::State sched();
  bool at_end() const { return pos_ == b_.size(); }

 private:
  void need(size_t n);
  std::vector<uint8_t> b_;
  size_t pos_ = 0;
};

// dia::io::write_file_atomic: unique temporary + fsync + rename + directory fsync. Throws
// std::runtime_error naming the path and the failing step.
void write_file_atomic_bytes(const std::string& path, const std::vector<uint8_t>& bytes);
void write_text_atomic(const std::string& path, const std::string& text);
// dia::io::read_file: a whole regular file (a FIFO or device is refused without blocking;
// a file over max_bytes is refused before reading). Throws std::runtime_error naming the path.
std::vector<uint8_t> read_file_bytes(const std::string& path, uint64_t max_bytes = uint64_t{1} << 34);

// Trainer state files (checkpoint/state_N.bin) carry a checksum over every byte (issue 12:
// a flipped byte outside the env-state section used to resume silently). Layout: the
// payload, then a 20-byte trailer: "DIA_SUM1" (8 bytes), the payload size (u64 LE), and
// the CRC-32 (IEEE, as zlib.crc32, u32 LE) of payload + magic + size. CRC-32 detects every
// error burst of up to 32 bits, so any single changed byte is always caught.
std::vector<uint8_t> seal_state(std::vector<uint8_t> payload);
// The payload of a sealed file; throws std::runtime_error("trainer state <what>: ...")
// naming the failure (too short, no trailer, size or checksum mismatch).
std::vector<uint8_t> unseal_state(std::vector<uint8_t> file, const std::string& what);
void write_state_file(const std::string& path, const std::vector<uint8_t>& payload);
std::vector<uint8_t> read_state_file(const std::string& path);

}  // namespace dia::finetune
