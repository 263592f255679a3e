#include "runtime/batch_split.h"

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <climits>

namespace dia {

namespace {

static_assert(sizeof(std::atomic<uint32_t>) == sizeof(uint32_t) &&
                  std::atomic<uint32_t>::is_always_lock_free,
              "the futex calls need an atomic word laid out as a plain 32-bit integer");

uint32_t* futex_word(std::atomic<uint32_t>& a) { return reinterpret_cast<uint32_t*>(&a); }

// Sleeps while *word == expected (returns at once otherwise, or on a spurious wake-up:
// every caller re-checks in a loop).
void futex_wait(std::atomic<uint32_t>& word, uint32_t expected) {
  syscall(SYS_futex, futex_word(word), FUTEX_WAIT_PRIVATE, expected, nullptr, nullptr, 0);
}

void futex_wake(std::atomic<uint32_t>& word, int count) {
  syscall(SYS_futex, futex_word(word), FUTEX_WAKE_PRIVATE, count, nullptr, nullptr, 0);
}

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield" ::: "memory");
#endif
}

// Spins up to kSpinIterations while keep_spinning(word); returns the last value read.
template <class Pred>
uint32_t spin_while(const std::atomic<uint32_t>& word, Pred keep_spinning) {
  uint32_t v = word.load(std::memory_order_acquire);
  for (int i = 0; i < BatchSplit::kSpinIterations && keep_spinning(v); ++i) {
    cpu_relax();
    v = word.load(std::memory_order_acquire);
  }
  return v;
}

}  // namespace

BatchSplit::BatchSplit(int parts) : parts_(parts < 1 ? 1 : parts) {
  workers_.reserve(static_cast<size_t>(parts_ - 1));
  try {
    for (int p = 1; p < parts_; ++p) workers_.emplace_back(&BatchSplit::worker_main, this, p);
  } catch (...) {
    // The destructor does not run for a half-built object: stop the started ones here.
    stop_ = true;
    generation_.fetch_add(1, std::memory_order_seq_cst);
    futex_wake(generation_, INT_MAX);
    for (std::thread& t : workers_) t.join();
    throw;
  }
}

BatchSplit::~BatchSplit() {
  stop_ = true;  // published by the generation bump below
  generation_.fetch_add(1, std::memory_order_seq_cst);
  futex_wake(generation_, INT_MAX);  // unconditionally: a worker may be about to sleep
  for (std::thread& t : workers_) t.join();
}

void BatchSplit::run(PartFn fn, void* context) {
  if (parts_ == 1) {
    fn(context, 0);
    return;
  }
  fn_ = fn;
  context_ = context;
  pending_.store(static_cast<uint32_t>(parts_ - 1), std::memory_order_relaxed);
  // Publishes fn_, context_ and pending_ (release) and orders against the load of
  // sleeping_workers_ (seq_cst): a worker that announced its sleep before this bump is
  // woken, one that announces it after re-reads the generation and does not sleep.
  generation_.fetch_add(1, std::memory_order_seq_cst);
  if (sleeping_workers_.load(std::memory_order_seq_cst) != 0) futex_wake(generation_, INT_MAX);
  fn(context, 0);
  for (;;) {
    uint32_t left = spin_while(pending_, [](uint32_t v) { return v != 0; });
    if (left == 0) break;
    caller_sleeping_.store(1, std::memory_order_seq_cst);
    if (pending_.load(std::memory_order_seq_cst) == left) futex_wait(pending_, left);
    caller_sleeping_.store(0, std::memory_order_relaxed);
  }
}

void BatchSplit::worker_main(int part) {
  uint32_t seen = 0;  // the generation at construction: run() has not been called yet
  for (;;) {
    uint32_t g = spin_while(generation_, [seen](uint32_t v) { return v == seen; });
    while (g == seen) {
      sleeping_workers_.fetch_add(1, std::memory_order_seq_cst);
      if (generation_.load(std::memory_order_seq_cst) == seen) futex_wait(generation_, seen);
      sleeping_workers_.fetch_sub(1, std::memory_order_seq_cst);
      g = generation_.load(std::memory_order_acquire);
    }
    seen = g;
    if (stop_) return;
    fn_(context_, part);
    // The last part to finish wakes the caller if it sleeps (Dekker order with run()).
    if (pending_.fetch_sub(1, std::memory_order_seq_cst) == 1 &&
        caller_sleeping_.load(std::memory_order_seq_cst) != 0)
      futex_wake(pending_, 1);
  }
}

}  // namespace dia
