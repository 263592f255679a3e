// .dia bytes -> model: identifier, Verifier, CRC-32, then the Decoder copies every table
// into a PolicyModel (within a float budget) and validate() checks it. Never throws.
#include <algorithm>
#include <cstring>
#include <new>
#include <string>
#include <vector>

#include "runtime/bf16.h"
#include "runtime/checkpoint/checkpoint_internal.h"

namespace dia::checkpoint {
using namespace internal;
namespace {

// Decoding copies every float vector. The Verifier bounds each vector by the buffer size,
// but tables may share vectors (a DAG), so the copies are budgeted too: a small hostile
// file must not expand into gigabytes.
struct Decoder {
  Budget budget;
  std::string* error;
  LoadStatus status = LoadStatus::kBadCheckpoint;

  bool copy(const flatbuffers::Vector<float>* v, std::vector<float>& out,
            const std::string& field) {
    if (!v) {
      out.clear();
      return true;  // absent = empty; validate() reports the length
    }
    if (!budget.add(v->size(), field, error)) return false;
    out.resize(v->size());
    if (v->size()) std::memcpy(out.data(), v->data(), v->size() * sizeof(float));
    return true;
  }

  bool string(const flatbuffers::String* s, std::string& out, const std::string& field) {
    out.clear();
    if (!s) return true;
    if (s->size() > Limits::kMaxTextBytes)
      return fail(error, field, "longer than " + std::to_string(Limits::kMaxTextBytes));
    out.assign(s->c_str(), s->size());
    return true;
  }

  bool activation(fb::Activation a, Activation& out, const std::string& field) {
    const auto v = static_cast<unsigned>(a);
    if (v > static_cast<unsigned>(fb::Activation::MAX)) {
      status = LoadStatus::kUnsupported;
      return fail(error, field,
                  "unknown activation " + std::to_string(v) + " (written by a newer dia?)");
    }
    out = static_cast<Activation>(v);
    return true;
  }

  bool linear(const fb::Linear* l, LinearWeights& out, const std::string& p) {
    if (!l) return fail(error, p, "missing");
    out.in = l->in_features();
    out.out = l->out_features();
    out.bf16 = false;
    if (const auto* h = l->weight_bf16()) {
      // Schema version 3: widen each bf16 to the float it denotes (exact).
      if (l->weight() && l->weight()->size() != 0)
        return fail(error, p + ".weight_bf16", "present together with .weight (a Linear has one)");
      if (!budget.add(h->size(), p + ".weight_bf16", error)) return false;
      out.bf16 = true;
      out.weight.resize(h->size());
      for (flatbuffers::uoffset_t i = 0; i < h->size(); ++i) out.weight[i] = bf16_to_float(h->Get(i));
      return copy(l->bias(), out.bias, p + ".bias");
    }
    return copy(l->weight(), out.weight, p + ".weight") && copy(l->bias(), out.bias, p + ".bias");
  }

  bool mlp(const fb::Mlp* m, MlpWeights& out, const std::string& p) {
    if (!m) return fail(error, p, "missing");
    if (!activation(m->activation(), out.activation, p + ".activation")) return false;
    out.residual_style = m->residual_style();
    out.layers.clear();
    const auto* layers = m->layers();
    if (!layers) return fail(error, p + ".layers", "missing");
    if (layers->size() > static_cast<flatbuffers::uoffset_t>(Limits::kMaxLayers))
      return fail(error, p + ".layers",
                  "at most " + std::to_string(Limits::kMaxLayers) + " layers, got " +
                      std::to_string(layers->size()));
    out.layers.resize(layers->size());
    for (flatbuffers::uoffset_t i = 0; i < layers->size(); ++i)
      if (!linear(layers->Get(i), out.layers[i], at(p + ".layers", i))) return false;
    out.layer_norms.clear();
    if (const auto* norms = m->layer_norms()) {
      // validate() checks the count against the layers; this only bounds the allocation.
      if (norms->size() > static_cast<flatbuffers::uoffset_t>(Limits::kMaxLayers))
        return fail(error, p + ".layer_norms",
                    "at most " + std::to_string(Limits::kMaxLayers) + ", got " +
                        std::to_string(norms->size()));
      out.layer_norms.resize(norms->size());
      for (flatbuffers::uoffset_t i = 0; i < norms->size(); ++i) {
        const fb::LayerNorm* ln = norms->Get(i);
        const std::string np = at(p + ".layer_norms", i);
        if (!ln) return fail(error, np, "missing");
        out.layer_norms[i].eps = ln->eps();
        if (!copy(ln->weight(), out.layer_norms[i].weight, np + ".weight") ||
            !copy(ln->bias(), out.layer_norms[i].bias, np + ".bias"))
          return false;
      }
    }
    return true;
  }

  bool mlps(const flatbuffers::Vector<flatbuffers::Offset<fb::Mlp>>* v,
            std::vector<MlpWeights>& out, const std::string& p) {
    out.clear();
    if (!v) return true;
    if (v->size() > static_cast<flatbuffers::uoffset_t>(Limits::kMaxQHeads))
      return fail(
          error, p,
          "at most " + std::to_string(Limits::kMaxQHeads) + ", got " + std::to_string(v->size()));
    out.resize(v->size());
    for (flatbuffers::uoffset_t i = 0; i < v->size(); ++i)
      if (!mlp(v->Get(i), out[i], at(p, i))) return false;
    return true;
  }

  bool diffusion_mlp(const fb::DiffusionMlp* d, DiffusionMlpWeights& out, const std::string& p) {
    if (!d) return fail(error, p, "missing");
    out.time_dim = d->time_dim();
    out.cond_mlp.reset();
    if (d->cond_mlp() && !mlp(d->cond_mlp(), out.cond_mlp.emplace(), p + ".cond_mlp")) return false;
    return linear(d->time_fc1(), out.time_fc1, p + ".time_fc1") &&
           linear(d->time_fc2(), out.time_fc2, p + ".time_fc2") &&
           mlp(d->mlp(), out.mlp, p + ".mlp");
  }

  bool checkpoint(const fb::Checkpoint* c, PolicyModel& m) {
    m.schema_version = c->schema_version();
    if (m.schema_version == 0)
      return fail(error, "schema_version", "missing or 0 (the first version is 1)");
    if (m.schema_version > kSchemaVersion) {
      status = LoadStatus::kUnsupported;
      return fail(error, "schema_version",
                  std::to_string(m.schema_version) + " is newer than this library's " +
                      std::to_string(kSchemaVersion));
    }
    const fb::Metadata* md = c->metadata();
    if (!md) return fail(error, "metadata", "missing");
    if (!string(md->task_name(), m.metadata.task_name, "metadata.task_name") ||
        !string(md->config_text(), m.metadata.config_text, "metadata.config_text") ||
        !string(md->creator(), m.metadata.creator, "metadata.creator"))
      return false;

    const fb::Dimensions* d = c->dimensions();
    if (!d) return fail(error, "dimensions", "missing");
    m.dims.obs_dim = d->obs_dim();
    m.dims.action_dim = d->action_dim();
    m.dims.horizon_steps = d->horizon_steps();
    m.dims.act_steps = d->act_steps();
    m.dims.cond_steps = d->cond_steps();

    const fb::Normalization* n = c->normalization();
    if (!n) return fail(error, "normalization", "missing");
    if (!copy(n->obs_min(), m.normalization.obs_min, "normalization.obs_min") ||
        !copy(n->obs_max(), m.normalization.obs_max, "normalization.obs_max") ||
        !copy(n->action_min(), m.normalization.action_min, "normalization.action_min") ||
        !copy(n->action_max(), m.normalization.action_max, "normalization.action_max"))
      return false;
    const auto scaling = static_cast<unsigned>(n->obs_scaling());
    if (scaling > static_cast<unsigned>(fb::ObsScaling::MAX)) {
      status = LoadStatus::kUnsupported;
      return fail(error, "normalization.obs_scaling",
                  "unknown value " + std::to_string(scaling) + " (written by a newer dia?)");
    }
    m.normalization.obs_scaling = static_cast<ObsScaling>(scaling);

    const fb::Ddpm* q = c->ddpm();
    if (!q) return fail(error, "ddpm", "missing");
    m.ddpm.denoising_steps = q->denoising_steps();
    m.ddpm.ft_denoising_steps = q->ft_denoising_steps();
    if (!copy(q->betas(), m.ddpm.betas, "ddpm.betas") ||
        !copy(q->alphas_cumprod(), m.ddpm.alphas_cumprod, "ddpm.alphas_cumprod") ||
        !copy(q->alphas_cumprod_prev(), m.ddpm.alphas_cumprod_prev, "ddpm.alphas_cumprod_prev"))
      return false;
    m.ddpm.denoised_clip_value = q->denoised_clip_value();
    m.ddpm.randn_clip_value = q->randn_clip_value();
    const flatbuffers::Optional<float> clip = q->final_action_clip_value();
    if (clip.has_value())
      m.ddpm.final_action_clip_value = *clip;
    else
      m.ddpm.final_action_clip_value.reset();
    m.ddpm.min_sampling_denoising_std = q->min_sampling_denoising_std();
    m.ddpm.min_logprob_denoising_std = q->min_logprob_denoising_std();

    if (!diffusion_mlp(c->actor_pretrained(), m.actor_pretrained, "actor_pretrained") ||
        !diffusion_mlp(c->actor_finetuned(), m.actor_finetuned, "actor_finetuned"))
      return false;

    m.critics.reset();
    if (const fb::Critics* cr = c->critics()) {
      CriticWeights& cw = m.critics.emplace();
      if (cr->value() && !mlp(cr->value(), cw.value.emplace(), "critics.value")) return false;
      if (!mlps(cr->q_heads(), cw.q_heads, "critics.q_heads") ||
          !mlps(cr->q_target_heads(), cw.q_target_heads, "critics.q_target_heads"))
        return false;
      if (cr->inner_value() &&
          !diffusion_mlp(cr->inner_value(), cw.inner_value.emplace(), "critics.inner_value"))
        return false;
    }
    return true;
  }
};

std::string escape4(const uint8_t* p) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const unsigned char ch = p[i];
    if (ch >= 0x20 && ch < 0x7f) {
      s += static_cast<char>(ch);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", ch);
      s += buf;
    }
  }
  return s;
}

LoadStatus parse_aligned(const uint8_t* buf, size_t size, PolicyModel* out, Err e) {
  if (!fb::CheckpointBufferHasIdentifier(buf)) {
    fail(e, "",
         "not a dia checkpoint: bytes 4..7 are '" + escape4(buf + 4) + "', expected '" +
             std::string(kFileIdentifier) + "'");
    return LoadStatus::kBadCheckpoint;
  }
  if (!verify_structure(buf, size)) {
    fail(e, "", "FlatBuffers verification failed (truncated or corrupt file)");
    return LoadStatus::kBadCheckpoint;
  }
  const size_t off = checksum_offset(buf);
  if (off == 0) {
    fail(e, "checksum", "missing");
    return LoadStatus::kBadCheckpoint;
  }
  const uint32_t stored = flatbuffers::ReadScalar<uint32_t>(buf + off);
  const uint32_t actual = buffer_crc(buf, size, off);
  if (stored != actual) {
    char msg[128];
    std::snprintf(msg, sizeof msg,
                  "CRC-32 mismatch (stored %08x, computed %08x): the file is corrupt or truncated",
                  stored, actual);
    fail(e, "checksum", msg);
    return LoadStatus::kBadCheckpoint;
  }
  // FlatBuffers lets tables share one vector, so a small file could decode into a huge
  // model. Sharing is legal (a writer may deduplicate identical weights), but decoding may
  // not allocate more than 4x the file's own floats (plus slack for tiny files).
  Budget budget;
  budget.limit = std::min<uint64_t>(Limits::kMaxTotalFloats, 4 * (size / sizeof(float)) + 65536);
  Decoder dec{budget, e};
  if (!dec.checkpoint(fb::GetCheckpoint(buf), *out)) return dec.status;
  if (!validate(*out, e)) return LoadStatus::kBadCheckpoint;
  return LoadStatus::kOk;
}

}  // namespace

LoadStatus parse_with_status(const void* data, size_t size, PolicyModel* out,
                             std::string* error) noexcept {
  try {
    if (!out) {
      fail(error, "", "output model pointer is NULL");
      return LoadStatus::kBadCheckpoint;
    }
    if (size == 0) {
      fail(error, "", "empty buffer");
      return LoadStatus::kBadCheckpoint;
    }
    if (!data) {
      fail(error, "", "data is NULL");
      return LoadStatus::kBadCheckpoint;
    }
    // Root offset + identifier at least; and below FlatBuffers' 2 GiB limit, which its
    // Verifier asserts rather than checks.
    if (size < 8) {
      fail(error, "", "buffer of " + std::to_string(size) + " bytes is too small for a checkpoint");
      return LoadStatus::kBadCheckpoint;
    }
    if (size >= FLATBUFFERS_MAX_BUFFER_SIZE) {
      fail(error, "",
           "buffer of " + std::to_string(size) + " bytes exceeds FlatBuffers' 2 GiB limit");
      return LoadStatus::kBadCheckpoint;
    }
    // The accessors read scalars in place, so the buffer must be aligned for them (the
    // Verifier checks alignment relative to the address). Copy a misaligned buffer.
    const auto* bytes = static_cast<const uint8_t*>(data);
    if (reinterpret_cast<uintptr_t>(bytes) % alignof(uint64_t) != 0) {
      std::vector<uint64_t> aligned((size + 7) / 8);
      std::memcpy(aligned.data(), bytes, size);
      return parse_aligned(reinterpret_cast<const uint8_t*>(aligned.data()), size, out, error);
    }
    return parse_aligned(bytes, size, out, error);
  } catch (const std::bad_alloc&) {
    set_error_noexcept(error, [&] { return std::string("out of memory while loading the checkpoint"); });
    return LoadStatus::kOutOfMemory;
  } catch (...) {
    set_error_noexcept(error, [&] { return std::string("unexpected error while loading the checkpoint"); });
    return LoadStatus::kBadCheckpoint;
  }
}

bool parse(const void* data, size_t size, PolicyModel* out, std::string* error) noexcept {
  return parse_with_status(data, size, out, error) == LoadStatus::kOk;
}

}  // namespace dia::checkpoint
