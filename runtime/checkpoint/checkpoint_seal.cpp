// The frame around the tables: the FlatBuffers Verifier and the CRC-32 in
// Checkpoint.checksum (computed with its own 4 bytes read as zero), and detail::reseal().
#include "runtime/checkpoint/checkpoint_internal.h"
#include "runtime/checkpoint/crc32.h"

namespace dia::checkpoint {

namespace internal {

size_t checksum_offset(const uint8_t* buf) {
  const auto* root = flatbuffers::GetRoot<flatbuffers::Table>(buf);
  const uint8_t* p = root->GetAddressOf(fb::Checkpoint::VT_CHECKSUM);
  return p ? static_cast<size_t>(p - buf) : 0;
}

uint32_t buffer_crc(const uint8_t* buf, size_t size, size_t off) {
  const uint8_t zeros[4] = {0, 0, 0, 0};
  uint32_t crc = detail::crc32(buf, off);
  crc = detail::crc32(zeros, 4, crc);
  return detail::crc32(buf + off + 4, size - off - 4, crc);
}

bool verify_structure(const uint8_t* buf, size_t size) {
  flatbuffers::Verifier verifier(buf, size, /*max_depth=*/64, /*max_tables=*/1000000,
                                 /*check_alignment=*/true);
  return fb::VerifyCheckpointBuffer(verifier);
}

}  // namespace internal

using namespace internal;

bool detail::reseal(uint8_t* data, size_t size) {
  if (!data || size < 8 || size >= FLATBUFFERS_MAX_BUFFER_SIZE ||
      reinterpret_cast<uintptr_t>(data) % alignof(uint64_t) != 0 ||
      !fb::CheckpointBufferHasIdentifier(data) || !verify_structure(data, size))
    return false;
  const size_t off = checksum_offset(data);
  if (off == 0) return false;
  flatbuffers::WriteScalar<uint32_t>(data + off, buffer_crc(data, size, off));
  return true;
}

}  // namespace dia::checkpoint
