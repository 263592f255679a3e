// Run directories of `dia finetune` (issue 12, docs/RELIABILITY.md "Runs"): one process per
// run directory (an flock'ed lock file), no silent mixing of two runs in one directory,
// and never a run into a directory that is not meant for one ("/", $HOME, a non-empty
// directory that holds something else).
//
// A run directory is marked by the file ".dia_run" written when the run starts (older runs
// are recognised by their config.yaml plus checkpoint/latest).
#pragma once

#include <string>
#include <vector>

#include "trainer/finetune/finetune.h"

namespace dia::finetune {

// What to do with a directory that already holds a run.
enum class ExistingRun { kRefuse, kOverwrite, kResume };

// An exclusive advisory lock on RUN_DIR/.lock (flock, LOCK_EX | LOCK_NB), held until the
// object is destroyed or the process exits (the kernel drops it even after kill -9). The
// lock file records the holder's pid for the refusal message; it is never deleted, so two
// processes can never each hold a lock on a different inode of the same name.
class RunDirLock {
 public:
  // Throws std::runtime_error if another process holds the lock ("... is in use by
  // another dia process (pid N) ...") or the file cannot be created.
  explicit RunDirLock(const std::string& run_dir);
  ~RunDirLock();
  RunDirLock(const RunDirLock&) = delete;
  RunDirLock& operator=(const RunDirLock&) = delete;

 private:
  int fd_ = -1;
};

// True if `dir` holds a run (the marker, or config.yaml + checkpoint/latest).
bool is_run_dir(const std::string& dir);

// Throws std::runtime_error unless `dir` may hold a run: refuses "/", the home directory
// ($HOME) itself, and paths that exist but are not directories. Checks only the path.
void check_run_dir_path(const std::string& dir);

// The checks of prepare_fresh_run_dir without changing anything (no lock file either), so
// a refused directory is left exactly as it was. Returns true if `dir` holds a run that
// kOverwrite will delete.
bool check_fresh_run_dir(const std::string& dir, ExistingRun mode);

// Prepares `dir` for a fresh run, under `lock` (taken by the caller on the same dir, after
// check_run_dir_path): creates it if missing; an empty directory is used as it is; a
// directory holding a run is refused (kRefuse: the message names --resume and
// --overwrite) or emptied (kOverwrite: everything but .lock is removed, so no stale
// policy_N/state_N survives); any other non-empty directory is refused whatever `mode`.
// Writes the marker. kResume is the caller's business (Finetuner::resume) and refused here.
void prepare_fresh_run_dir(const std::string& dir, ExistingRun mode, const RunDirLock& lock);

// run_finetune_from_config (finetune.h) with the policy for an existing run in logdir:
// the path check, the lock (held for the whole run), then prepare_fresh_run_dir.
// run_finetune_from_config itself is this with ExistingRun::kRefuse.
std::string run_finetune_from_config(const std::string& config_path, const std::vector<std::string>& overrides,
                                     const FinetuneOptions& opt, ExistingRun mode);

}  // namespace dia::finetune
