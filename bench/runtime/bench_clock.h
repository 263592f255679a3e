// The clocks the runtime benches read: thread CPU time (what one act costs, whatever the
// shared machine's scheduler does), process CPU time (all of a batch split's threads) and
// wall time, each in seconds.
#pragma once

#include <chrono>
#include <ctime>

namespace dia::bench {

inline double cpu_seconds(clockid_t clock) {
  timespec ts;
  clock_gettime(clock, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}
inline double thread_cpu() { return cpu_seconds(CLOCK_THREAD_CPUTIME_ID); }
inline double process_cpu() { return cpu_seconds(CLOCK_PROCESS_CPUTIME_ID); }
inline double wall() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace dia::bench
