// Min-max scaling of observations and actions (SPEC 1), written once: the runtime applies
// it at the ABI boundary and the trainer to its demonstration data, so both see the same
// numbers bit for bit.
#pragma once

namespace dia {

// A scaled observation is clipped to +-kObsClip at run time (SPEC 1).
constexpr float kObsClip = 10.0f;

// x_n = 2 (x - min) / (max - min) - 1; a zero-range dimension maps to 0.
inline float normalize_value(float x, float lo, float hi) {
  const float range = hi - lo;
  return range == 0.0f ? 0.0f : 2.0f * (x - lo) / range - 1.0f;
}

// DPPO's low-dim env wrappers (ObsScaling::kDppoEpsilon, imported DPPO checkpoints):
// 2 ((x - min) / (max - min + 1e-6) - 0.5), not clipped; a zero range gives -1 at x = min.
inline float normalize_value_dppo(float x, float lo, float hi) {
  return 2.0f * ((x - lo) / (hi - lo + 1e-6f) - 0.5f);
}

// The inverse, for actions leaving the policy.
inline float unnormalize_value(float xn, float lo, float hi) { return (xn + 1.0f) * 0.5f * (hi - lo) + lo; }

}  // namespace dia
