// A fixed team of worker threads for splitting one act_batch call over several cores
// (issue 13 item 2; docs/RUNTIME.md "Batch split"). The threads are started once, when the
// session is made, and joined when it is freed; run() hands them work without allocating,
// locking or, while they are still spinning, making any system call.
//
// Why spin-then-futex and not a mutex + condition variable: a condition variable needs a
// mutex that the caller and every woken worker take on each call (a lock on the act path,
// priority inversion against a real-time caller, and a thundering herd on the mutex when
// the workers wake). Here the hand-off is two atomic words: a generation counter the
// workers watch and a count of parts still running that the caller watches. Each side
// spins for a short, bounded time (kSpinIterations pause instructions, some tens of
// microseconds) so that back-to-back calls -- a trainer's rollouts, a benchmark -- never
// enter the kernel, and then sleeps on the word with FUTEX_WAIT so that an idle session
// costs no CPU between a controller's periods. The waker makes the FUTEX_WAKE system call
// only when the other side has announced that it sleeps. Linux only (the project's
// platform); the atomics alone give the happens-before order, the futex only parks.
#pragma once

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

namespace dia {

class BatchSplit {
 public:
  // The work of one part; part 0 runs on the calling thread, part p >= 1 on worker p.
  // Must not throw (the act path never does).
  using PartFn = void (*)(void* context, int part);

  // Starts parts - 1 worker threads (parts >= 1; 1 starts none). Throws std::system_error
  // if the system refuses a thread (every thread started before is joined first) and
  // std::bad_alloc if memory runs out.
  explicit BatchSplit(int parts);
  // Stops and joins the workers. Must not run concurrently with run().
  ~BatchSplit();
  BatchSplit(const BatchSplit&) = delete;
  BatchSplit& operator=(const BatchSplit&) = delete;

  int parts() const { return parts_; }

  // Calls fn(context, p) once for every p in [0, parts()): p = 0 on the calling thread,
  // the others on the workers, and returns when all have returned; everything the parts
  // wrote is then visible to the caller. One caller at a time (a session is used by one
  // thread at a time). No allocation, no lock.
  void run(PartFn fn, void* context);

  // Bound of each side's spin before it sleeps on the futex.
  // 2048 pause instructions: roughly 20-150 us depending on the CPU's pause latency,
  // against act_batch times of 0.1-10 ms, so a worker that has just finished keeps its
  // core a small fraction of a call and an idle session sleeps.
  static constexpr int kSpinIterations = 1 << 11;

 private:
  void worker_main(int part);

  const int parts_;
  PartFn fn_ = nullptr;  // written by run() before the generation bump, read after it
  void* context_ = nullptr;
  bool stop_ = false;                                // likewise; set by the destructor
  alignas(64) std::atomic<uint32_t> generation_{0};  // futex word the workers sleep on
  std::atomic<uint32_t> sleeping_workers_{0};
  alignas(64) std::atomic<uint32_t> pending_{
      0};  // parts 1.. not yet done; futex word of the caller
  std::atomic<uint32_t> caller_sleeping_{0};
  std::vector<std::thread> workers_;
};

}  // namespace dia
