// Model -> .dia bytes: serialize() (validated), detail::serialize_unchecked(), and the
// schema version a model needs. The byte layout is FlatBuffers' builder order below; the
// checkpoint tests and the trainer's resume tests compare written files byte for byte.
#include <string>
#include <vector>

#include "runtime/bf16.h"
#include "runtime/checkpoint/checkpoint_internal.h"

namespace dia::checkpoint {
using namespace internal;
namespace {

using Fbb = flatbuffers::FlatBufferBuilder;

flatbuffers::Offset<flatbuffers::Vector<float>> floats(Fbb& fbb, const std::vector<float>& v) {
  // The schema's force_align: 32 (FlatBuffers 2.0.8 asserts alignment <= 32 in debug builds).
  fbb.ForceVectorAlignment(v.size(), sizeof(float), 32);
  return fbb.CreateVector(v);
}

flatbuffers::Offset<fb::Linear> write_linear(Fbb& fbb, const LinearWeights& l) {
  if (l.bf16) {
    // Schema version 3: weight_bf16 instead of weight (validate() has checked that every
    // value is a bf16, so the narrowing is exact).
    std::vector<uint16_t> h(l.weight.size());
    for (size_t i = 0; i < h.size(); ++i) h[i] = bf16_from_float(l.weight[i]);
    fbb.ForceVectorAlignment(h.size(), sizeof(uint16_t), 32);
    const auto wh = fbb.CreateVector(h);
    const auto b = floats(fbb, l.bias);
    return fb::CreateLinear(fbb, l.in, l.out, 0, b, wh);
  }
  const auto w = floats(fbb, l.weight);
  const auto b = floats(fbb, l.bias);
  return fb::CreateLinear(fbb, l.in, l.out, w, b);
}

flatbuffers::Offset<fb::Mlp> write_mlp(Fbb& fbb, const MlpWeights& m) {
  std::vector<flatbuffers::Offset<fb::Linear>> layers;
  layers.reserve(m.layers.size());
  for (const LinearWeights& l : m.layers) layers.push_back(write_linear(fbb, l));
  const auto lv = fbb.CreateVector(layers);
  // Absent when there are none, so a model without them has no trace of the field.
  flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<fb::LayerNorm>>> nv = 0;
  if (!m.layer_norms.empty()) {
    std::vector<flatbuffers::Offset<fb::LayerNorm>> norms;
    norms.reserve(m.layer_norms.size());
    for (const LayerNormWeights& ln : m.layer_norms) {
      const auto w = floats(fbb, ln.weight);
      const auto b = floats(fbb, ln.bias);
      norms.push_back(fb::CreateLayerNorm(fbb, w, b, ln.eps));
    }
    nv = fbb.CreateVector(norms);
  }
  return fb::CreateMlp(fbb, static_cast<fb::Activation>(m.activation), m.residual_style, lv, nv);
}

flatbuffers::Offset<fb::DiffusionMlp> write_diffusion_mlp(Fbb& fbb, const DiffusionMlpWeights& d) {
  const auto t1 = write_linear(fbb, d.time_fc1);
  const auto t2 = write_linear(fbb, d.time_fc2);
  const auto mlp = write_mlp(fbb, d.mlp);
  const flatbuffers::Offset<fb::Mlp> cond = d.cond_mlp ? write_mlp(fbb, *d.cond_mlp) : 0;
  return fb::CreateDiffusionMlp(fbb, d.time_dim, t1, t2, mlp, cond);
}

flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<fb::Mlp>>> write_mlps(
    Fbb& fbb, const std::vector<MlpWeights>& v) {
  std::vector<flatbuffers::Offset<fb::Mlp>> heads;
  heads.reserve(v.size());
  for (const MlpWeights& m : v) heads.push_back(write_mlp(fbb, m));
  return fbb.CreateVector(heads);
}

uint64_t mlp_floats(const MlpWeights& m) {
  uint64_t n = 0;
  for (const LinearWeights& l : m.layers) n += l.weight.size() + l.bias.size();
  for (const LayerNormWeights& l : m.layer_norms) n += l.weight.size() + l.bias.size();
  return n;
}

uint64_t dmlp_floats(const DiffusionMlpWeights& d) {
  return d.time_fc1.weight.size() + d.time_fc1.bias.size() + d.time_fc2.weight.size() +
         d.time_fc2.bias.size() + mlp_floats(d.mlp) + (d.cond_mlp ? mlp_floats(*d.cond_mlp) : 0);
}

bool uses_v2(const MlpWeights& w) {
  return (w.activation != Activation::kMish && w.activation != Activation::kReLU) || !w.layer_norms.empty();
}
bool uses_v2(const DiffusionMlpWeights& w) { return w.cond_mlp.has_value() || uses_v2(w.mlp); }

}  // namespace

uint32_t required_schema_version(const PolicyModel& m) {
  bool v2 = m.normalization.obs_scaling != ObsScaling::kMinMaxClip || uses_v2(m.actor_pretrained) ||
            uses_v2(m.actor_finetuned);
  if (m.critics) {
    const CriticWeights& c = *m.critics;
    if (c.value) v2 = v2 || uses_v2(*c.value);
    for (const MlpWeights& h : c.q_heads) v2 = v2 || uses_v2(h);
    for (const MlpWeights& h : c.q_target_heads) v2 = v2 || uses_v2(h);
    if (c.inner_value) v2 = v2 || uses_v2(*c.inner_value);
  }
  if (actor_weights_bf16(m)) return 3;
  return v2 ? 2 : 1;
}

std::vector<uint8_t> serialize(const PolicyModel& model) {
  std::string error;
  if (!validate(model, &error))
    throw std::invalid_argument("dia checkpoint: refusing to write an invalid model: " + error);
  return detail::serialize_unchecked(model);
}

std::vector<uint8_t> detail::serialize_unchecked(const PolicyModel& model) {
  // Reserve roughly the final size so the builder does not regrow through every doubling.
  uint64_t n = model.normalization.obs_min.size() * 2 + model.normalization.action_min.size() * 2 +
               model.ddpm.betas.size() * 3;
  n += dmlp_floats(model.actor_pretrained) + dmlp_floats(model.actor_finetuned);
  if (model.critics) {
    const CriticWeights& c = *model.critics;
    if (c.value) n += mlp_floats(*c.value);
    for (const MlpWeights& m : c.q_heads) n += mlp_floats(m);
    for (const MlpWeights& m : c.q_target_heads) n += mlp_floats(m);
    if (c.inner_value) n += dmlp_floats(*c.inner_value);
  }
  Fbb fbb(static_cast<size_t>(n * sizeof(float) + 4096 + model.metadata.config_text.size()));

  const auto task = fbb.CreateString(model.metadata.task_name);
  const auto config = fbb.CreateString(model.metadata.config_text);
  const auto creator = fbb.CreateString(model.metadata.creator);
  const auto metadata = fb::CreateMetadata(fbb, task, config, creator);

  const Dimensions& d = model.dims;
  const auto dims = fb::CreateDimensions(fbb, d.obs_dim, d.action_dim, d.horizon_steps, d.act_steps,
                                         d.cond_steps);

  const Normalization& nm = model.normalization;
  const auto obs_min = floats(fbb, nm.obs_min);
  const auto obs_max = floats(fbb, nm.obs_max);
  const auto act_min = floats(fbb, nm.action_min);
  const auto act_max = floats(fbb, nm.action_max);
  const auto norm = fb::CreateNormalization(fbb, obs_min, obs_max, act_min, act_max,
                                            static_cast<fb::ObsScaling>(nm.obs_scaling));

  const DdpmConstants& q = model.ddpm;
  const auto betas = floats(fbb, q.betas);
  const auto abar = floats(fbb, q.alphas_cumprod);
  const auto abar_prev = floats(fbb, q.alphas_cumprod_prev);
  fb::DdpmBuilder ddpm_builder(fbb);
  ddpm_builder.add_denoising_steps(q.denoising_steps);
  ddpm_builder.add_ft_denoising_steps(q.ft_denoising_steps);
  ddpm_builder.add_betas(betas);
  ddpm_builder.add_alphas_cumprod(abar);
  ddpm_builder.add_alphas_cumprod_prev(abar_prev);
  ddpm_builder.add_denoised_clip_value(q.denoised_clip_value);
  ddpm_builder.add_randn_clip_value(q.randn_clip_value);
  if (q.final_action_clip_value)
    ddpm_builder.add_final_action_clip_value(*q.final_action_clip_value);
  ddpm_builder.add_min_sampling_denoising_std(q.min_sampling_denoising_std);
  ddpm_builder.add_min_logprob_denoising_std(q.min_logprob_denoising_std);
  const auto ddpm = ddpm_builder.Finish();

  const auto pre = write_diffusion_mlp(fbb, model.actor_pretrained);
  const auto ft = write_diffusion_mlp(fbb, model.actor_finetuned);

  flatbuffers::Offset<fb::Critics> critics = 0;
  if (model.critics) {
    const CriticWeights& c = *model.critics;
    const flatbuffers::Offset<fb::Mlp> value = c.value ? write_mlp(fbb, *c.value) : 0;
    const auto q_heads = write_mlps(fbb, c.q_heads);
    const auto q_targets = write_mlps(fbb, c.q_target_heads);
    const flatbuffers::Offset<fb::DiffusionMlp> inner =
        c.inner_value ? write_diffusion_mlp(fbb, *c.inner_value) : 0;
    critics = fb::CreateCritics(fbb, value, q_heads, q_targets, inner);
  }

  // The checksum field must be stored even while it is 0 (its default), so force defaults
  // for the root table only.
  fbb.ForceDefaults(true);
  const auto root = fb::CreateCheckpoint(fbb, required_schema_version(model), metadata, dims, norm, ddpm, pre, ft,
                                         critics, /*checksum=*/0);
  fbb.ForceDefaults(false);
  fb::FinishCheckpointBuffer(fbb, root);
  std::vector<uint8_t> bytes(fbb.GetBufferPointer(), fbb.GetBufferPointer() + fbb.GetSize());
  const size_t off = checksum_offset(bytes.data());
  flatbuffers::WriteScalar<uint32_t>(bytes.data() + off,
                                     buffer_crc(bytes.data(), bytes.size(), off));
  return bytes;
}

}  // namespace dia::checkpoint
