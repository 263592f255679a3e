// .dia files: read_file (a whole regular file within Limits::kMaxFileBytes, then parse)
// and write_file_atomic, both over the runtime's io module (runtime/io/file_io.h).
#include <algorithm>
#include <new>
#include <string>
#include <vector>

#include "runtime/checkpoint/checkpoint_internal.h"
#include "runtime/io/file_io.h"

namespace dia::checkpoint {
using namespace internal;

LoadStatus read_file_with_status(const std::string& path, PolicyModel* out,
                                 std::string* error) noexcept {
  try {
    // Below FlatBuffers' 2 GiB limit too, which its Verifier asserts rather than checks.
    const uint64_t max_bytes =
        std::min<uint64_t>(Limits::kMaxFileBytes, FLATBUFFERS_MAX_BUFFER_SIZE - 1);
    std::vector<uint8_t> buf;  // from operator new: aligned for parse(), no second copy
    std::string io_error;
    switch (io::read_file(path, max_bytes, &buf, &io_error)) {
      case io::ReadResult::kOk:
        break;
      case io::ReadResult::kTooLarge:
        // "'p' is N bytes, more than the M allowed (larger than any valid checkpoint)"
        fail(error, "", io_error + " (larger than any valid checkpoint)");
        return LoadStatus::kBadCheckpoint;
      case io::ReadResult::kIoError:
        fail(error, "", io_error);
        return LoadStatus::kIoError;
    }
    const LoadStatus s = parse_with_status(buf.data(), buf.size(), out, error);
    if (s != LoadStatus::kOk && error) *error = path + ": " + *error;
    return s;
  } catch (const std::bad_alloc&) {
    set_error_noexcept(error,
                       [&] { return std::string("out of memory while reading '" + path + "'"); });
    return LoadStatus::kOutOfMemory;
  } catch (...) {
    return LoadStatus::kIoError;
  }
}

bool read_file(const std::string& path, PolicyModel* out, std::string* error) noexcept {
  return read_file_with_status(path, out, error) == LoadStatus::kOk;
}

void write_file_atomic(const std::string& path, const PolicyModel& model) {
  const std::vector<uint8_t> bytes = serialize(model);
  io::write_file_atomic(path, bytes);
}

}  // namespace dia::checkpoint
