// libFuzzer harness: dia_policy_load_buffer on arbitrary bytes, then one act (issue 12,
// docs/RELIABILITY.md). A .dia carries a CRC-32 of the whole file, so a random mutation
// would almost never get past it; when the first input byte is even and the rest passes
// the FlatBuffers Verifier, the checksum is recomputed (detail::reseal) so the mutation
// reaches the decoder, the semantic checks and the sampler. Odd first byte: the bytes are
// loaded as they are (the verifier and checksum paths). Bits 2-3 of the first byte pick the
// session's weight format (dia_session_params.weights).
//
// Failure = any sanitizer report, a crash, or an act that returns DIA_OK with a non-finite
// action (the non-finite guard of include/dia.h), which aborts.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "dia.h"
#include "runtime/checkpoint/checkpoint.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const bool reseal = (data[0] & 1) == 0;
  std::vector<uint8_t> buf(data + 1, data + size);
  if (reseal && !buf.empty()) dia::checkpoint::detail::reseal(buf.data(), buf.size());
  dia_policy* policy = nullptr;
  if (dia_policy_load_buffer(buf.data(), buf.size(), &policy) != DIA_OK) return 0;
  dia_policy_info info;
  info.struct_size = sizeof info;
  if (dia_policy_get_info(policy, &info) != DIA_OK) std::abort();
  dia_session_params p = dia_session_default_params();
  p.deterministic = data[0] & 2 ? 0 : 1;
  // Bits 2-3: the session's weight format (issue 13 item 3), so every loaded checkpoint also
  // runs the bf16 packing and kernels, and a bf16 file (schema 3) the float32 widening.
  p.weights = (data[0] >> 2) % 3;  // DIA_WEIGHTS_CHECKPOINT, _FP32, _BF16
  dia_session* s = nullptr;
  if (dia_session_create(policy, &p, &s) == DIA_OK) {
    const size_t O = static_cast<size_t>(info.cond_steps) * static_cast<size_t>(info.obs_dim);
    const size_t A = static_cast<size_t>(info.horizon_steps) * static_cast<size_t>(info.action_dim);
    std::vector<float> obs(O, 0.0f), act(A, 0.0f);
    // Observations from the input's tail (raw floats, any value but NaN/Inf... the guard
    // refuses those): the non-finite guard must hold for every finite observation.
    for (size_t i = 0; i < O && 4 * (i + 1) <= buf.size(); ++i) {
      float v;
      std::memcpy(&v, buf.data() + buf.size() - 4 * (i + 1), 4);
      obs[i] = std::isfinite(v) ? v : 0.0f;
    }
    const dia_status st = dia_policy_act(s, obs.data(), O, act.data(), A);
    if (st == DIA_OK) {
      for (float v : act)
        if (!std::isfinite(v)) {
          std::fprintf(stderr, "dia_policy_act returned DIA_OK with a non-finite action\n");
          std::abort();
        }
    } else if (st != DIA_ERR_NON_FINITE) {
      std::fprintf(stderr, "dia_policy_act: unexpected %s\n", dia_status_string(st));
      std::abort();
    }
    dia_session_free(s);
  }
  dia_policy_free(policy);
  return 0;
}
