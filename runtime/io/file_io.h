// Whole-file reads and atomic writes: the one implementation used by checkpoints
// (runtime/checkpoint), the trainer's state and text files (trainer/finetune/run_state.h)
// and the demonstration writer (trainer/dataset/robomimic_hdf5.cpp).
//
// Why one module: every file this project writes must survive a crash or a full disk with
// either the old or the complete new contents, and every file it reads may be hostile (a
// FIFO that blocks, a sparse file of terabytes). Those rules are easy to get subtly wrong;
// three copies had drifted apart (a fixed temporary name, an ignored directory fsync).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace dia::io {

enum class ReadResult : int {
  kOk = 0,
  kIoError,   // missing, unreadable, not a regular file, shrank while read
  kTooLarge,  // larger than the caller's max_bytes (refused from its size)
};

// Reads the whole file at `path` into *out (resized to its size). Only a regular file is
// read: the open does not block on a FIFO and anything else (directory, device, socket) is
// refused at once. A file larger than max_bytes is refused from its size before a byte is
// read, so a huge sparse file costs nothing. On failure returns the kind and sets *error
// (may be NULL) to a message naming the path, e.g. "'x.dia' is not a regular file"; *out
// is then unspecified. Throws only std::bad_alloc. The buffer comes from operator new,
// so its data() is aligned for any fundamental type (FlatBuffers readers rely on 8).
ReadResult read_file(const std::string& path, uint64_t max_bytes, std::vector<uint8_t>* out,
                     std::string* error);

// As above; throws std::runtime_error with the message on failure.
std::vector<uint8_t> read_file(const std::string& path, uint64_t max_bytes);

// Writes `size` bytes to `path` atomically: a temporary file with a unique name in the
// same directory (mkstemp: "<path>.tmp.XXXXXX", so concurrent writers never share one),
// written in full, fsync'ed, closed, renamed over `path`, then the directory fsync'ed so
// the rename itself survives a crash. Afterwards `path` holds either its old contents or
// the complete new ones, whatever happened. The file gets mode 0644 (ordinary shareable
// files; umask does not apply). Throws std::runtime_error("write_file_atomic: <step>
// '<path>': <errno text>") for every failing step, including the final directory fsync
// (then the new file is in place but its durability is not guaranteed); a directory that
// cannot be fsync'ed at all (EINVAL, some filesystems) is not an error. The temporary
// file is removed on every failure.
void write_file_atomic(const std::string& path, const void* data, size_t size);
void write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes);
void write_file_atomic(const std::string& path, const std::string& text);

namespace detail {
// For tests only: the next write_file_atomic fails at `step` as if its system call had
// set errno to `err` (the step is skipped, the cleanup runs as for a real failure). One
// shot; kNone clears it. Not thread safe against concurrent writers.
enum class WriteStep : int { kNone = 0, kCreate, kWrite, kFsync, kClose, kRename, kDirFsync };
void inject_write_failure(WriteStep step, int err);
}  // namespace detail

}  // namespace dia::io
