// libFuzzer harness: the trainer-state reader (trainer/finetune/run_state.cpp): the
// checksum trailer (unseal_state) and the ByteReader, driven through the DIA_FT2 field
// order of Finetuner's load_state (trainer/finetune/finetune.cpp) as far as it is
// independent of a live run (the env-state blob is read as a string). When the first
// byte is even the rest is sealed first, so mutations reach the field reader; odd: the
// bytes are unsealed as they are. Failure = a crash, a sanitizer report, an exception
// other than std::runtime_error, or an allocation beyond the input's size (a length
// field must never make the reader allocate more than the file holds).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include "trainer/finetune/run_state.h"

using dia::finetune::ByteReader;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  std::vector<uint8_t> file(data + 1, data + size);
  if ((data[0] & 1) == 0) file = dia::finetune::seal_state(std::move(file));
  try {
    std::vector<uint8_t> payload = dia::finetune::unseal_state(std::move(file), "fuzz");
    const size_t n = payload.size();
    ByteReader r(std::move(payload));
    size_t floats = 0;
    auto bounded = [&](size_t count, size_t width) {
      floats += count * width;
      if (floats > n) {
        std::fprintf(stderr, "reader returned more data (%zu bytes) than the input holds (%zu)\n", floats, n);
        std::abort();
      }
    };
    r.u64();  // magic
    r.i64();  // itr
    r.i64();  // env_steps
    r.u64();  // session counter
    for (int i = 0; i < 4; ++i) r.rng();
    r.f64();
    r.f64();
    r.f64();
    bounded(r.f64s().size(), 8);
    const uint64_t nopt = 2 + (r.u64() & 7);
    for (uint64_t i = 0; i < nopt; ++i) {
      const auto a = r.adam();
      bounded(a.exp_avg.size() + a.exp_avg_sq.size(), 4);
    }
    r.sched();
    r.sched();
    r.u64();
    bounded(r.f32s().size(), 4);
    bounded(r.f32s().size(), 4);
    const uint64_t rows = r.u64();
    for (uint64_t i = 0; i < rows && i < 1000000; ++i) {
      bounded(r.str().size(), 1);
      bounded(r.str().size(), 1);
    }
    bounded(r.str().size(), 1);
    (void)r.at_end();
  } catch (const std::runtime_error&) {
  }
  return 0;
}
