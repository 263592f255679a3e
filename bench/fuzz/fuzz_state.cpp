// libFuzzer harness: the trainer-state reader, as `dia finetune --resume` runs it: the
// checksum trailer (unseal_state, trainer/finetune/run_state.cpp) and the one decoder of
// the DIA_FT4 / DIA_FT3 payload (decode_trainer_state, trainer/finetune/trainer_state.cpp).
// When the first byte is even the rest is sealed first, so mutations reach the decoder;
// odd: the bytes are unsealed as they are. Failure = a crash, a sanitizer report, an
// exception other than std::runtime_error, or a decoded state holding more array data than
// the input (a length field must never make the reader allocate more than the file holds).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include "trainer/finetune/run_state.h"
#include "trainer/finetune/trainer_state.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  std::vector<uint8_t> file(data + 1, data + size);
  if ((data[0] & 1) == 0) file = dia::finetune::seal_state(std::move(file));
  try {
    const std::vector<uint8_t> payload = dia::finetune::unseal_state(std::move(file), "fuzz");
    const dia::finetune::TrainerState s = dia::finetune::decode_trainer_state(payload);
    // Bytes of array data the decoder returned; each element was read from the input.
    size_t bytes = 8 * s.scaler.ret.size() + 4 * (s.carry_obs_raw.size() + s.carry_done.size()) + s.env_state.size();
    for (const auto* o : {&s.actor_opt, &s.value_opt, &s.vk_opt})
      bytes += 4 * (o->exp_avg.size() + o->exp_avg_sq.size());
    for (const auto& o : s.q_opt) bytes += 4 * (o.exp_avg.size() + o.exp_avg_sq.size());
    for (const auto& q : s.q_replay)
      bytes += 4 * (q.obs.size() + q.actions.size() + q.rewards.size() + q.last_obs.size() + q.final_obs.size() +
                    q.dones.size() + q.terminated.size() + q.truncated.size());
    if (bytes > payload.size()) {
      std::fprintf(stderr, "decoded %zu bytes of arrays from a %zu-byte payload\n", bytes, payload.size());
      std::abort();
    }
  } catch (const std::runtime_error&) {
  }
  return 0;
}
