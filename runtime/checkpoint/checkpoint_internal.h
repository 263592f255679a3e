// Shared by the checkpoint sources (validate, encode, decode, seal, file, equal); not
// installed, not for use outside runtime/checkpoint.
#pragma once

#include <flatbuffers/flatbuffers.h>

#include <cstdint>
#include <cstdio>
#include <string>

#include "dia_checkpoint_generated.h"
#include "runtime/checkpoint/checkpoint.h"

// Float vectors are copied with memcpy, which is only the wire format on little-endian hosts.
static_assert(FLATBUFFERS_LITTLEENDIAN, "dia checkpoints assume a little-endian host");

namespace dia::checkpoint::internal {

namespace fb = ::dia_fb;
using Err = std::string*;

// ---- messages: "<field path>: <what>", e.g. "critics.q_heads[1].layers[0].in: expected 6, got 5"

inline bool fail(Err e, const std::string& field, const std::string& what) {
  if (e) *e = field.empty() ? what : field + ": " + what;
  return false;
}

inline std::string at(const std::string& base, size_t i) {
  return base + "[" + std::to_string(i) + "]";
}

inline std::string fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

// Running total of floats over the whole model, so the sum of individually bounded parts
// is bounded too (validate), and decoding a file whose tables share vectors cannot expand
// it without bound (decode).
struct Budget {
  uint64_t floats = 0;
  uint64_t limit = Limits::kMaxTotalFloats;
  bool add(uint64_t n, const std::string& field, Err e) {
    floats += n;
    if (floats > limit)
      return fail(e, field, "model exceeds " + std::to_string(limit) + " floats in total");
    return true;
  }
};

// The noexcept loaders' last resort: set *error if a message can still be built (building
// it may itself throw, e.g. std::bad_alloc), and never let that escape.
template <typename MakeMessage>
void set_error_noexcept(std::string* error, MakeMessage make) noexcept {
  if (!error) return;
  try {
    *error = make();
  } catch (...) {
  }
}

// ---- sealing (checkpoint_seal.cpp): the FlatBuffers Verifier and the checksum field

// Bounds, offsets, alignment, nesting depth and table count of every object reachable from
// the root; after this, reading through the generated accessors is memory safe.
bool verify_structure(const uint8_t* buf, size_t size);
// Byte offset of Checkpoint.checksum in a verified buffer, or 0 if the field is absent
// (offset 0 is the root offset, never a field).
size_t checksum_offset(const uint8_t* buf);
// CRC of the buffer with the 4 checksum bytes read as zero.
uint32_t buffer_crc(const uint8_t* buf, size_t size, size_t off);

// ---- bf16 weights (checkpoint_bf16.cpp): validate()'s placement rule for LinearWeights::bf16
bool check_bf16_placement(const PolicyModel& m, Err e);

}  // namespace dia::checkpoint::internal
