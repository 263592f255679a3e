// libFuzzer harness: the robomimic HDF5 dataset reader (trainer/dataset/robomimic_hdf5.cpp)
// on arbitrary file contents. The bytes go to an in-memory file (memfd) opened by path, so
// the reader runs exactly as on disk without touching the disk. Failure = a crash or a
// sanitizer report in our reader; an exception is the expected outcome for bad files.
// libhdf5 itself is Debian's (not instrumented): a crash inside it still stops the fuzzer.
#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <exception>
#include <string>

#include "trainer/dataset/robomimic_hdf5.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const int fd = memfd_create("dia-fuzz-hdf5", 0);
  if (fd < 0) return 0;
  if (ftruncate(fd, 0) != 0 || pwrite(fd, data, size, 0) != static_cast<ssize_t>(size)) return 0;
  const std::string path = "/proc/self/fd/" + std::to_string(fd);
  try {
    const dia::data::DemoSet set = dia::data::read_robomimic_hdf5(path);
    (void)set;
  } catch (const std::exception&) {
  }
  return 0;
}
