// The in-memory form of a .dia checkpoint: what the loader produces, what the writer
// consumes, and what the trainer fills. Plain data, no behaviour beyond shape queries, so
// every half of dia can use it without depending on the others (ARCHITECTURE.md).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace dia {

// DPPO's activation_dict (values as dia_checkpoint.fbs; kELU.. are schema version 2).
enum class Activation : uint8_t {
  kMish = 0,
  kReLU = 1,
  kELU = 2,
  kGELU = 3,
  kTanh = 4,
  kSoftplus = 5
};
constexpr Activation kLastActivation = Activation::kSoftplus;

// How raw observations are scaled (dia_checkpoint.fbs ObsScaling; kDppoEpsilon is schema
// version 2): SPEC 1's clipped min-max map, or DPPO's wrappers' 2((x-min)/(max-min+1e-6)-0.5).
enum class ObsScaling : uint8_t { kMinMaxClip = 0, kDppoEpsilon = 1 };

// nn.LayerNorm of width weight.size(): (x - mean) / sqrt(biased var + eps) * weight + bias.
struct LayerNormWeights {
  std::vector<float> weight;
  std::vector<float> bias;
  float eps = 1e-5f;
};

// y = W x + b with W row-major [out x in] (PyTorch nn.Linear layout).
struct LinearWeights {
  int32_t in = 0;
  int32_t out = 0;
  std::vector<float> weight;  // out * in
  std::vector<float> bias;    // out
  // Stored as bf16 (schema version 3, Linear.weight_bf16): every weight is exactly a bf16
  // value (low 16 bits zero) and `weight` holds those values widened to float, so code that
  // reads `weight` sees the stored model exactly. Only the actors' mlp / cond_mlp layers
  // (all or none); checkpoint::validate enforces both rules.
  bool bf16 = false;
};

// DPPO's MLP / ResidualMLP (SPEC 2). With residual_style the layers are
// [Linear(in,h), (L1,L2) x n_blocks, Linear(h,out)]; without it one Linear per hidden
// width then Linear(h,out). The activation follows every hidden Linear; the output is
// identity. layer_norms (DPPO's use_layernorm, empty = none): with residual_style two per
// block (norm1 before the first activation, norm2 after L1, before the second); without it
// one per hidden Linear, after the Linear and before its activation.
struct MlpWeights {
  Activation activation = Activation::kMish;
  bool residual_style = true;
  std::vector<LinearWeights> layers;
  std::vector<LayerNormWeights> layer_norms;
};

// DPPO's DiffusionMLP actor: time embedding (sinusoid of width time_dim, then
// Linear(d,2d)-Mish-Linear(2d,d)), then the MLP on concat(x, temb, obs) -> eps. With
// cond_mlp (DPPO's cond_mlp_dims; actors only) the observation is first encoded by that
// non-residual MLP, and its output (width c) takes the obs slot: concat(x, temb, enc(obs)).
struct DiffusionMlpWeights {
  int32_t time_dim = 0;
  LinearWeights time_fc1;  // time_dim -> 2 time_dim
  LinearWeights time_fc2;  // 2 time_dim -> time_dim
  MlpWeights mlp;          // Ta*Da + time_dim + (To*Do or c) -> Ta*Da
  std::optional<MlpWeights> cond_mlp;  // To*Do -> c, residual_style false
};

// Critics kept so the trainer can resume from the same file (SPEC 2, 6).
// Input layouts: V: obs (To*Do). Q: concat(obs, chunk Ta*Da). V_k: concat(obs, x_k Ta*Da,
// temb(k) of width time_dim) with the time embedding MLP as in the actor.
struct CriticWeights {
  std::optional<MlpWeights> value;                 // outer V(s)
  std::vector<MlpWeights> q_heads;                 // ensemble; estimate = mean
  std::vector<MlpWeights> q_target_heads;          // target copies (same count as q_heads)
  std::optional<DiffusionMlpWeights> inner_value;  // V_k(s, x_k, k), output width 1
};

// DDPM constants (SPEC 3). The schedule arrays are stored so another language can sample
// without recomputing them; the loader checks they match ddpm.h's cosine schedule shape
// rules (length K, values in range) but uses the stored values.
struct DdpmConstants {
  int32_t denoising_steps = 0;     // K
  int32_t ft_denoising_steps = 0;  // K_ft (<= K)
  std::vector<float> betas;        // K
  std::vector<float> alphas_cumprod;       // K
  std::vector<float> alphas_cumprod_prev;  // K
  float denoised_clip_value = 1.0f;
  float randn_clip_value = 3.0f;
  std::optional<float> final_action_clip_value;
  float min_sampling_denoising_std = 0.1f;
  float min_logprob_denoising_std = 0.1f;
};

struct Dimensions {
  int32_t obs_dim = 0;        // Do
  int32_t action_dim = 0;     // Da
  int32_t horizon_steps = 0;  // Ta
  int32_t act_steps = 0;
  int32_t cond_steps = 1;     // To
};

// Min-max scaling constants of the demonstration data (SPEC 1), per dimension.
struct Normalization {
  std::vector<float> obs_min, obs_max;        // Do each
  std::vector<float> action_min, action_max;  // Da each
  ObsScaling obs_scaling = ObsScaling::kMinMaxClip;
};

struct Metadata {
  std::string task_name;
  std::string config_text;  // free-form, the YAML the trainer ran with
  std::string creator;      // the program that wrote it, e.g. "dia <version> demo"
};

struct PolicyModel {
  uint32_t schema_version = 0;  // filled by the reader; the writer writes its own
  Metadata metadata;
  Dimensions dims;
  Normalization normalization;
  DdpmConstants ddpm;
  DiffusionMlpWeights actor_pretrained;  // runs the steps with t >= K_ft
  DiffusionMlpWeights actor_finetuned;   // runs the steps with t < K_ft
  std::optional<CriticWeights> critics;
};

}  // namespace dia
