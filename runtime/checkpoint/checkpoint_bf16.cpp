// bf16 actor weights in a model (schema version 3, issue 13 item 3): where they may be,
// and the conversion `dia_convert --weights bf16` runs.
#include <cmath>
#include <string>

#include "runtime/bf16.h"
#include "runtime/checkpoint/checkpoint_internal.h"

namespace dia::checkpoint {
using namespace internal;

namespace {

// f(layer) for both actors' mlp and cond_mlp layers, in a fixed order (M: PolicyModel or
// const PolicyModel).
template <typename M, typename F>
void for_each_actor_linear(M& m, F f) {
  for (auto* a : {&m.actor_pretrained, &m.actor_finetuned}) {
    for (auto& l : a->mlp.layers) f(l);
    if (a->cond_mlp)
      for (auto& l : a->cond_mlp->layers) f(l);
  }
}

bool no_bf16(const MlpWeights& m, const std::string& p, Err e) {
  for (size_t i = 0; i < m.layers.size(); ++i)
    if (m.layers[i].bf16)
      return fail(e, at(p + ".layers", i) + ".weight_bf16",
                  "bf16 weights are only allowed in the actors' mlp and cond_mlp layers");
  return true;
}

bool no_bf16(const DiffusionMlpWeights& d, const std::string& p, Err e) {
  if (d.time_fc1.bf16)
    return fail(e, p + ".time_fc1.weight_bf16",
                "bf16 weights are not allowed in the time embedding");
  if (d.time_fc2.bf16)
    return fail(e, p + ".time_fc2.weight_bf16",
                "bf16 weights are not allowed in the time embedding");
  return true;
}

}  // namespace

bool actor_weights_bf16(const PolicyModel& m) {
  const auto& L = m.actor_pretrained.mlp.layers;
  return !L.empty() && L[0].bf16;
}

namespace internal {
// validate()'s rule for the bf16 flags: actor mlp / cond_mlp layers all or none, nowhere
// else (the runtime packs a whole policy in one weight format; the critics and the time
// embedding are trainer / load-time math kept exact).
bool check_bf16_placement(const PolicyModel& m, Err e) {
  const bool want = actor_weights_bf16(m);
  bool ok = true;
  std::string where;
  int idx = 0;
  for_each_actor_linear(m, [&](const LinearWeights& l) {
    if (ok && l.bf16 != want) {
      ok = false;
      where = "actor Linear #" + std::to_string(idx);
    }
    ++idx;
  });
  if (!ok)
    return fail(e, where,
                std::string("is ") + (want ? "float32" : "bf16") +
                    " while actor_pretrained.mlp.layers[0] is " + (want ? "bf16" : "float32") +
                    " (the actors' layers are bf16 all or none)");
  if (!no_bf16(m.actor_pretrained, "actor_pretrained", e) ||
      !no_bf16(m.actor_finetuned, "actor_finetuned", e))
    return false;
  if (m.critics) {
    const CriticWeights& c = *m.critics;
    if (c.value && !no_bf16(*c.value, "critics.value", e)) return false;
    for (size_t i = 0; i < c.q_heads.size(); ++i)
      if (!no_bf16(c.q_heads[i], at("critics.q_heads", i), e)) return false;
    for (size_t i = 0; i < c.q_target_heads.size(); ++i)
      if (!no_bf16(c.q_target_heads[i], at("critics.q_target_heads", i), e)) return false;
    if (c.inner_value && (!no_bf16(*c.inner_value, "critics.inner_value", e) ||
                          !no_bf16(c.inner_value->mlp, "critics.inner_value.mlp", e)))
      return false;
  }
  return true;
}
}  // namespace internal

bool convert_to_bf16(PolicyModel* model, std::string* error) {
  Err e = error;
  if (!model) return fail(e, "", "model is NULL");
  // Refuse before changing anything: NaN / Inf / out-of-bound weights have no meaningful
  // bf16 (validate names the first one), and a model that is already bf16 is left alone.
  if (!validate(*model, e)) return false;
  bool ok = true;
  for_each_actor_linear(*model, [&](LinearWeights& l) {
    for (float& w : l.weight) w = bf16_round(w);
    l.bf16 = true;
  });
  // Rounding moves a value by at most 2^-8 relative and no value <= 1e15 rounds above it
  // (the midpoint past the bf16 below 1e15 is 1.0006e15); validate again all the same.
  ok = validate(*model, e);
  return ok;
}

void convert_to_fp32(PolicyModel* model) {
  for_each_actor_linear(*model, [](LinearWeights& l) { l.bf16 = false; });
}

bool convert_file(const std::string& in, const std::string& out, const std::string& weights,
                  std::string* error) {
  Err e = error;
  if (weights != "bf16" && weights != "fp32") return fail(e, "", "weights must be bf16 or fp32, not '" + weights + "'");
  PolicyModel model;
  std::string msg;
  if (!read_file(in, &model, &msg)) return fail(e, "", in + ": " + msg);
  if (weights == "bf16") {
    if (!convert_to_bf16(&model, &msg)) return fail(e, "", in + ": cannot convert to bf16: " + msg);
  } else {
    convert_to_fp32(&model);
  }
  try {
    write_file_atomic(out, model);
  } catch (const std::exception& ex) {
    return fail(e, "", "writing " + out + ": " + ex.what());
  }
  return true;
}

}  // namespace dia::checkpoint
