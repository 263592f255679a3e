// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, as zlib.crc32): the checksum of
// every .dia file (Checkpoint.checksum) and of the trainer's state files (DIA_SUM1 trailer,
// trainer/finetune/run_state.h).
#pragma once

#include <cstddef>
#include <cstdint>

namespace dia::checkpoint::detail {

// The CRC of `size` bytes at `data`; `crc` continues a previous call's result, so
// crc32(b, n, crc32(a, m)) is the CRC of a followed by b. crc32(nullptr, 0) is 0.
uint32_t crc32(const void* data, size_t size, uint32_t crc = 0);

}  // namespace dia::checkpoint::detail
