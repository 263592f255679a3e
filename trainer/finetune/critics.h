// The critics of DPPO and DIA (SPEC 2, 5, 6) with their optimisers: the outer value V(s),
// the Q ensemble (N heads and their target copies) and the inner value V_k(s, x_k, k).
// Held behind a unique_ptr and never moved once built, because the optimisers keep
// pointers into the networks' storage (trainer/nn/layers.h ParamRef).
#pragma once

#include <memory>
#include <vector>

#include "runtime/model.h"
#include "trainer/finetune/chunk_pool.h"
#include "trainer/finetune/finetune_config.h"
#include "trainer/nn/networks.h"
#include "trainer/nn/replicas.h"
#include "trainer/optim/adamw.h"

namespace dia::finetune {

using MatF = nn::Mat<float>;

struct Critics {
  nn::Mlp<float> value;
  optim::AdamW value_opt;
  bool has_dia = false;  // Q ensemble and V_k present (method: dia)
  int x_dim = 0, obs_size = 0;  // Ta*Da, To*Do
  std::vector<nn::Mlp<float>> q, q_target;
  std::vector<optim::AdamW> q_opt;
  nn::DiffusionMlp<float> vk;
  optim::AdamW vk_opt;

  // Fresh PyTorch-default initialisation (V from stream 5, Q heads 6, V_k 7 of `seed`), or
  // the weights of `saved` when given (resume).
  static std::unique_ptr<Critics> create(const FinetuneConfig& cfg, const Dimensions& dims,
                                         uint64_t seed, const CriticWeights* saved);
  CriticWeights to_weights() const;
  // The networks of a saved checkpoint for evaluation only (no optimiser state; the probe).
  // has_dia when V, the Q heads and V_k are all present. Throws std::invalid_argument if
  // the outer V is missing.
  static std::unique_ptr<Critics> for_evaluation(const CriticWeights& saved, const Dimensions& dims);

  // Batched evaluation, sample-major inputs mapped as [width x n] columns. Each network is
  // evaluated in chunks of exactly one width, the last chunk padded by repeating its last
  // column (whose outputs are dropped): with set_eval_widths() giving the widths the
  // updates train at, a network's workspaces keep one size and evaluating it allocates
  // nothing after the first time (issue 10). The `out` forms reuse the caller's vector.
  void value_of(const float* obs, int n, std::vector<float>& out);
  std::vector<float> value_of(const float* obs, int n);
  // Qhat = mean over heads, or min with aggregation kMin (target heads if `target`); chunks
  // [n x Ta*Da]. The heads run in parallel on `pool` when it is set (each head is its own
  // network: same bits).
  void q_of(const float* obs, const float* chunks, int n, bool target, std::vector<float>& out);
  std::vector<float> q_of(const float* obs, const float* chunks, int n, bool target);
  // V_k(s, x, k) per column.
  void vk_of(const MatF& obs, const MatF& x, const std::vector<int>& k, std::vector<float>& out);
  std::vector<float> vk_of(const MatF& obs, const MatF& x, const std::vector<int>& k);
  // Columns per evaluation chunk: V and the Q heads (decisions), V_k (vk_decisions x
  // positions columns, split like the V_k update's minibatch into nn::chunks_for's chunks of
  // whole decisions, run on `pool` through vk_replicas()). Unset: chunks of up to 4096
  // columns through vk itself.
  void set_eval_widths(int v, int q, int vk_decisions, int positions);
  // V_k and its copies for the fixed column chunks (trainer/nn/replicas.h), made on first use.
  nn::Replicas<nn::DiffusionMlp<float>>& vk_replicas();
  ChunkPool* pool = nullptr;  // the trainer's threads (not owned); nullptr = this thread
  // head(h) for every Q head h, on `pool` when it is set (each head is its own network and
  // optimiser: the same bits either way).
  template <class F>
  void for_each_q_head(F& head) {
    const int H = static_cast<int>(q.size());
    if (pool) {
      pool->run(H, head);
    } else {
      for (int h = 0; h < H; ++h) head(h);
    }
  }
  QAggregation aggregation = QAggregation::kMean;  // dia.q_aggregation
  // q_target := tau q + (1 - tau) q_target, parameter by parameter: every head, or head h.
  // update_q_target may run for distinct heads on different threads once
  // prepare_q_targets() has run (it collects the parameter lists, which allocates).
  void update_q_targets(double tau);
  void prepare_q_targets();
  void update_q_target(int h, double tau);

 private:
  int width_v_ = 0, width_q_ = 0, vk_decisions_ = 0, vk_positions_ = 0;  // 0: not set
  std::unique_ptr<nn::Replicas<nn::DiffusionMlp<float>>> vk_replicas_;
  struct VkChunk {
    MatF vo, vx;
    std::vector<int> kk;
  };
  std::vector<VkChunk> vk_chunks_;
  std::vector<nn::ParamList<float>> q_params_, q_target_params_;  // for update_q_targets
  MatF xv_, xq_, vo_, vx_;  // evaluation inputs, one chunk wide
  std::vector<int> kk_;
  std::vector<std::vector<float>> head_out_;  // per-head outputs of one chunk
};

}  // namespace dia::finetune
