#include "trainer/finetune/run_dir.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "trainer/finetune/run_state.h"

namespace fs = std::filesystem;

namespace dia::finetune {

namespace {
constexpr const char* kMarker = ".dia_run";
constexpr const char* kLock = ".lock";

fs::path canonical_or_absolute(const std::string& p) {
  std::error_code ec;
  fs::path c = fs::weakly_canonical(fs::absolute(p), ec);
  return ec ? fs::absolute(p).lexically_normal() : c;
}
}  // namespace

RunDirLock::RunDirLock(const std::string& run_dir) {
  std::error_code ec;
  fs::create_directories(run_dir, ec);
  if (ec) throw std::runtime_error("cannot create run directory " + run_dir + ": " + ec.message());
  const std::string path = (fs::path(run_dir) / kLock).string();
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw std::runtime_error("cannot create lock file " + path + ": " + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    char buf[32] = {0};
    const ssize_t n = ::pread(fd_, buf, sizeof buf - 1, 0);
    std::string holder = n > 0 ? std::string(buf, static_cast<size_t>(n)) : std::string("unknown");
    while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK)
      throw std::runtime_error("run directory " + run_dir + " is in use by another dia process (pid " + holder +
                               ", lock " + path + "); wait for it to finish or use another logdir");
    throw std::runtime_error("cannot lock " + path + ": " + std::strerror(err));
  }
  // Record the holder (for the message above); the lock, not this text, is what counts.
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd_, 0) == 0) {
    const ssize_t w = ::pwrite(fd_, pid.data(), pid.size(), 0);
    (void)w;
  }
}

RunDirLock::~RunDirLock() {
  if (fd_ >= 0) ::close(fd_);  // closing the last descriptor releases the flock
}

bool is_run_dir(const std::string& dir) {
  std::error_code ec;
  const fs::path d(dir);
  return fs::exists(d / kMarker, ec) ||
         (fs::exists(d / "config.yaml", ec) && fs::exists(d / "checkpoint" / "latest", ec));
}

void check_run_dir_path(const std::string& dir) {
  if (dir.empty()) throw std::runtime_error("logdir is empty");
  const fs::path c = canonical_or_absolute(dir);
  if (c == c.root_path())
    throw std::runtime_error("logdir '" + dir + "' is the filesystem root; give a directory for this run");
  if (const char* home = std::getenv("HOME"); home && *home) {
    if (c == canonical_or_absolute(home))
      throw std::runtime_error("logdir '" + dir + "' is the home directory itself; give a directory for this run");
  }
  std::error_code ec;
  if (fs::exists(c, ec) && !fs::is_directory(c, ec))
    throw std::runtime_error("logdir '" + dir + "' exists and is not a directory");
}

// Refuses what a fresh run must not touch; returns whether `dir` holds entries to remove.
bool check_fresh_run_dir(const std::string& dir, ExistingRun mode) {
  if (mode == ExistingRun::kResume) throw std::logic_error("fresh run dir: kResume");
  std::error_code ec;
  if (!fs::exists(dir, ec)) return false;
  bool empty = true;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name != kLock) empty = false;
  }
  if (empty) return false;
  if (!is_run_dir(dir))
    throw std::runtime_error("logdir '" + dir + "' is a non-empty directory that holds no dia run; refusing to "
                             "write a run into it (give a new or empty directory)");
  if (mode == ExistingRun::kRefuse)
    throw std::runtime_error("logdir '" + dir + "' already holds a run; pass --resume " + dir +
                             " to continue it, or --overwrite to delete it and start again");
  return true;
}

void prepare_fresh_run_dir(const std::string& dir, ExistingRun mode, const RunDirLock&) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error("cannot create run directory " + dir + ": " + ec.message());
  // Checked again under the lock: another process may have started a run in between.
  if (check_fresh_run_dir(dir, mode)) {
    // kOverwrite: remove the old run entirely, so none of its policy_N / state_N / metrics
    // can be mistaken for the new run's. The lock stays (we hold it).
    std::vector<fs::path> old;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().filename() != kLock) old.push_back(e.path());
    for (const auto& p : old) {
      fs::remove_all(p, ec);
      if (ec) throw std::runtime_error("--overwrite: cannot remove " + p.string() + ": " + ec.message());
    }
  }
  write_text_atomic((fs::path(dir) / kMarker).string(), "dia fine-tuning run directory (see docs/RELIABILITY.md)\n");
}

}  // namespace dia::finetune
