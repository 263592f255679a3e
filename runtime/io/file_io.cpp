#include "runtime/io/file_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace dia::io {
namespace {

bool fail(std::string* error, const std::string& what) {
  if (error) *error = what;
  return false;
}

std::string quoted(const std::string& path) { return "'" + path + "'"; }

// ---- test hook ----------------------------------------------------------------------------

std::atomic<int> g_inject_step{0};
std::atomic<int> g_inject_err{0};

// The errno to fake at `step` (clearing the injection), or 0 to run the real call.
int injected(detail::WriteStep step) {
  int want = static_cast<int>(step);
  if (!g_inject_step.compare_exchange_strong(want, 0)) return 0;
  return g_inject_err.load();
}

// Runs `call` (a system call returning 0 on success) unless a failure is injected at `s`;
// returns the errno of the failure, or 0.
template <typename Call>
int step(detail::WriteStep s, Call call) {
  if (const int e = injected(s)) return e;
  return call() == 0 ? 0 : errno;
}

// Removes the temporary file on every path out of write_file_atomic but success.
struct TempFile {
  std::string path;
  int fd = -1;
  bool keep = false;
  ~TempFile() {
    if (fd >= 0) ::close(fd);
    if (!keep && !path.empty()) ::unlink(path.c_str());
  }
};

[[noreturn]] void write_error(const std::string& what, const std::string& path, int err) {
  throw std::runtime_error("write_file_atomic: " + what + " " + quoted(path) + ": " +
                           std::strerror(err));
}

}  // namespace

void detail::inject_write_failure(WriteStep step, int err) {
  g_inject_err.store(err);
  g_inject_step.store(static_cast<int>(step));
}

// ---- reading ------------------------------------------------------------------------------

ReadResult read_file(const std::string& path, uint64_t max_bytes, std::vector<uint8_t>* out,
                     std::string* error) {
  // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer forever; the
  // mode check below refuses it (and every other non-regular file) at once.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) {
    fail(error, "cannot open " + quoted(path) + ": " + std::strerror(errno));
    return ReadResult::kIoError;
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    fail(error, "cannot stat " + quoted(path) + ": " + std::strerror(errno));
    return ReadResult::kIoError;
  }
  if (!S_ISREG(st.st_mode)) {
    fail(error, quoted(path) + " is not a regular file");
    return ReadResult::kIoError;
  }
  const auto size = static_cast<uint64_t>(st.st_size);
  if (size > max_bytes) {
    fail(error, quoted(path) + " is " + std::to_string(size) + " bytes, more than the " +
                    std::to_string(max_bytes) + " allowed");
    return ReadResult::kTooLarge;
  }
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags >= 0) ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);  // plain blocking reads
  out->resize(static_cast<size_t>(size));
  size_t done = 0;
  while (done < size) {
    const ssize_t r = ::read(fd, out->data() + done, size - done);
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) {
      fail(error, "cannot read " + quoted(path) + ": " + std::strerror(errno));
      return ReadResult::kIoError;
    }
    if (r == 0) {
      fail(error, quoted(path) + " shrank while being read");
      return ReadResult::kIoError;
    }
    done += static_cast<size_t>(r);
  }
  return ReadResult::kOk;
}

std::vector<uint8_t> read_file(const std::string& path, uint64_t max_bytes) {
  std::vector<uint8_t> bytes;
  std::string error;
  if (read_file(path, max_bytes, &bytes, &error) != ReadResult::kOk)
    throw std::runtime_error(error);
  return bytes;
}

// ---- writing ------------------------------------------------------------------------------

void write_file_atomic(const std::string& path, const void* data, size_t size) {
  using detail::WriteStep;
  if (path.empty()) throw std::runtime_error("write_file_atomic: empty path");
  if (!data && size > 0)
    throw std::runtime_error("write_file_atomic: NULL data for " + quoted(path));
  const size_t slash = path.find_last_of('/');
  const std::string dir =
      slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));

  // Same directory as the target, so rename() is atomic (same filesystem); mkostemp makes
  // the name unique and creates the file exclusively.
  TempFile tmp;
  std::string templ = path + ".tmp.XXXXXX";
  int err = injected(WriteStep::kCreate);
  if (!err) {
    tmp.fd = ::mkostemp(templ.data(), O_CLOEXEC);
    if (tmp.fd < 0) err = errno;
  }
  if (err) write_error("cannot create a temporary file next to", path, err);
  tmp.path = templ;
  // mkostemp creates 0600; these are ordinary shareable files.
  if (::fchmod(tmp.fd, 0644) != 0) write_error("cannot chmod temporary file for", path, errno);

  const auto* bytes = static_cast<const uint8_t*>(data);
  if ((err = injected(WriteStep::kWrite)) != 0) write_error("cannot write", tmp.path, err);
  size_t done = 0;
  while (done < size) {
    const ssize_t w = ::write(tmp.fd, bytes + done, size - done);
    if (w < 0 && errno == EINTR) continue;
    if (w < 0) write_error("cannot write", tmp.path, errno);
    done += static_cast<size_t>(w);
  }
  err = step(WriteStep::kFsync, [&] { return ::fsync(tmp.fd); });
  if (err != 0) write_error("cannot fsync", tmp.path, err);
  // A failed close may report a delayed write error (NFS, quotas): the data is not safe.
  err = step(WriteStep::kClose, [&] {
    const int fd = tmp.fd;
    tmp.fd = -1;
    return ::close(fd);
  });
  if (err != 0) write_error("cannot close", tmp.path, err);
  err = step(WriteStep::kRename, [&] { return ::rename(tmp.path.c_str(), path.c_str()); });
  if (err != 0) write_error("cannot rename temporary file to", path, err);
  tmp.keep = true;

  // Make the rename itself durable. Filesystems that cannot fsync a directory say EINVAL.
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) write_error("cannot open the directory of", path, errno);
  err = step(WriteStep::kDirFsync, [&] { return ::fsync(dfd); });
  ::close(dfd);
  if (err != 0 && err != EINVAL)
    throw std::runtime_error("write_file_atomic: cannot fsync the directory of " + quoted(path) +
                             " (the new file is in place, but the rename may not survive a "
                             "crash): " +
                             std::strerror(err));
}

void write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes) {
  write_file_atomic(path, bytes.data(), bytes.size());
}

void write_file_atomic(const std::string& path, const std::string& text) {
  write_file_atomic(path, text.data(), text.size());
}

}  // namespace dia::io
