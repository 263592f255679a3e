// The networks of SPEC 2, assembled from trainer/nn/layers.h: DPPO's MLP / ResidualMLP
// (critics V(s), Q(s, chunk)) and DiffusionMLP (the actor; with another input order and a
// 1-wide output, the inner value V_k(s, x_k, k)). Each converts to and from the checkpoint
// structs of runtime/model.h and exposes a flat ParamList so one AdamW/EMA serves all.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "runtime/model.h"
#include "runtime/rng.h"
#include "trainer/nn/layers.h"

namespace dia::nn {

// DPPO's MLP (residual_style false) or ResidualMLP (true), model/common/mlp.py:
//   residual: Linear(in, h) -> n_blocks x [x + L2(act(L1(act(x))))] -> Linear(h, out)
//             with n_blocks = (len(mlp_dims) - 1) / 2 and every width equal to h. Note that
//             no activation sits between the first Linear and the first block, nor between
//             the last block and the output Linear: the blocks are pre-activation.
//   plain:    [Linear(., h_i) -> act] per width -> Linear(h_last, out).
// With use_layernorm (DPPO's key): plain puts a LayerNorm (eps 1e-5) between each hidden
// Linear and its activation; residual puts two in each block (layers.h ResidualBlock,
// eps 1e-6). The output activation is identity.
template <typename T>
class Mlp {
 public:
  static constexpr double kPlainNormEps = 1e-5;  // nn.LayerNorm's default
  Mlp() = default;
  Mlp(int in, const std::vector<int>& mlp_dims, int out, Activation act, bool residual_style,
      bool use_layernorm = false)
      : act_kind_(act), residual_(residual_style), norms_(use_layernorm) {
    if (in <= 0 || out <= 0 || mlp_dims.empty())
      throw std::invalid_argument("Mlp: need in > 0, out > 0 and at least one hidden width");
    for (int h : mlp_dims)
      if (h <= 0) throw std::invalid_argument("Mlp: mlp_dims entries must be > 0");
    if (residual_style) {
      const int h = mlp_dims[0];
      for (int d : mlp_dims)
        if (d != h)
          throw std::invalid_argument("Mlp: residual_style needs all mlp_dims equal (DPPO's ResidualMLP)");
      if ((mlp_dims.size() - 1) % 2 != 0)
        throw std::invalid_argument(
            "Mlp: residual_style needs an odd number of mlp_dims (1 + 2 per residual block), got " +
            std::to_string(mlp_dims.size()));
      hidden_.emplace_back(in, h);
      for (size_t i = 0; i < (mlp_dims.size() - 1) / 2; ++i) blocks_.emplace_back(h, act, use_layernorm);
      out_ = Linear<T>(h, out);
    } else {
      int prev = in;
      for (int h : mlp_dims) {
        hidden_.emplace_back(prev, h);
        acts_.emplace_back(act);
        if (use_layernorm) norms_list_.emplace_back(h, kPlainNormEps);
        prev = h;
      }
      out_ = Linear<T>(prev, out);
    }
  }

  int in_dim() const { return hidden_.front().in(); }
  int out_dim() const { return out_.out(); }
  Activation activation() const { return act_kind_; }
  bool residual_style() const { return residual_; }
  bool use_layernorm() const { return norms_; }

  // Linear layers initialised in the order of to_weights().layers (LayerNorms start at
  // weight 1, bias 0 and draw nothing).
  void init_pytorch(PhiloxStream& rng) {
    for (auto* l : linears()) l->init_pytorch(rng);
  }

  const Mat<T>& forward(const Mat<T>& x) {
    if (residual_) {
      // Past the first layer every input is the previous layer's output, which stays put
      // until this network's next forward: the layers keep references, not copies.
      const Mat<T>* h = &hidden_[0].forward(x);
      for (auto& blk : blocks_) h = &blk.forward_ref(*h);
      return out_.forward_ref(*h);
    }
    const Mat<T>* h = &x;
    for (size_t i = 0; i < hidden_.size(); ++i) {
      h = i == 0 ? &hidden_[0].forward(*h) : &hidden_[i].forward_ref(*h);
      if (norms_) h = &norms_list_[i].forward(*h);
      h = &acts_[i].forward_ref(*h);
    }
    return out_.forward_ref(*h);
  }
  // dL/dx, a reference into the first layer's workspace (valid until the next backward).
  const Mat<T>& backward(const Mat<T>& dy) {
    const Mat<T>* g = &out_.backward(dy);
    if (residual_) {
      for (size_t i = blocks_.size(); i-- > 0;) g = &blocks_[i].backward(*g);
      return hidden_[0].backward(*g);
    }
    for (size_t i = hidden_.size(); i-- > 0;) {
      g = &acts_[i].backward(*g);
      if (norms_) g = &norms_list_[i].backward(*g);
      g = &hidden_[i].backward(*g);
    }
    return *g;
  }
  void zero_grad() {  // per minibatch: no linears() vector (it would allocate)
    for (auto& l : hidden_) l.zero_grad();
    for (auto& blk : blocks_) blk.zero_grad();
    for (auto& n : norms_list_) n.zero_grad();
    out_.zero_grad();
  }
  // The linear layers' parameters named by their checkpoint index ("layers.i"), the norms
  // by theirs in MlpWeights.layer_norms ("norms.j"): a residual block's norms follow its
  // two linears, a plain MLP's norms follow all linears. Without norms the list is the one
  // of the networks before use_layernorm existed (saved optimiser states keep their order).
  void params(ParamList<T>& out, const std::string& prefix = "mlp") {
    auto lin = [&](Linear<T>& l, size_t i) { l.params(out, prefix + ".layers." + std::to_string(i)); };
    auto norm = [&](LayerNorm<T>& n, size_t j) { n.params(out, prefix + ".norms." + std::to_string(j)); };
    if (residual_) {
      lin(hidden_[0], 0);
      for (size_t b = 0; b < blocks_.size(); ++b) {
        lin(blocks_[b].l1, 1 + 2 * b);
        lin(blocks_[b].l2, 2 + 2 * b);
        if (norms_) {
          norm(blocks_[b].n1, 2 * b);
          norm(blocks_[b].n2, 2 * b + 1);
        }
      }
      lin(out_, 1 + 2 * blocks_.size());
      return;
    }
    for (size_t i = 0; i < hidden_.size(); ++i) lin(hidden_[i], i);
    lin(out_, hidden_.size());
    for (size_t j = 0; j < norms_list_.size(); ++j) norm(norms_list_[j], j);
  }
  ParamList<T> params() {
    ParamList<T> p;
    params(p);
    return p;
  }

  // MlpWeights.layers: residual [first, block0.l1, block0.l2, ..., out]; plain [hidden..., out].
  // MlpWeights.layer_norms (runtime/model.h): residual [block0.norm1, block0.norm2, ...];
  // plain one per hidden Linear.
  MlpWeights to_weights() const {
    MlpWeights w;
    w.activation = act_kind_;
    w.residual_style = residual_;
    for (const auto* l : const_cast<Mlp*>(this)->linears()) w.layers.push_back(l->to_weights());
    if (norms_) {
      for (const auto& blk : blocks_) {
        w.layer_norms.push_back(blk.n1.to_weights());
        w.layer_norms.push_back(blk.n2.to_weights());
      }
      for (const auto& n : norms_list_) w.layer_norms.push_back(n.to_weights());
    }
    return w;
  }
  static Mlp from_weights(const MlpWeights& w) {
    const size_t n = w.layers.size();
    if (n < 2) throw std::invalid_argument("MlpWeights: need at least 2 layers");
    if (static_cast<int>(w.activation) > static_cast<int>(kLastActivation))
      throw std::invalid_argument("MlpWeights: unknown activation " + std::to_string(static_cast<int>(w.activation)));
    std::vector<int> dims;
    for (size_t i = 0; i + 1 < n; ++i) dims.push_back(w.layers[i].out);
    const bool norms = !w.layer_norms.empty();
    Mlp m(w.layers.front().in, dims, w.layers.back().out, w.activation, w.residual_style, norms);
    const auto ls = m.linears();
    for (size_t i = 0; i < n; ++i) {
      if (w.layers[i].in != ls[i]->in() || w.layers[i].out != ls[i]->out())
        throw std::invalid_argument("MlpWeights: layer " + std::to_string(i) + " has shape " +
                                    std::to_string(w.layers[i].out) + "x" + std::to_string(w.layers[i].in) +
                                    ", expected " + std::to_string(ls[i]->out()) + "x" +
                                    std::to_string(ls[i]->in()));
      *ls[i] = Linear<T>::from_weights(w.layers[i]);
    }
    if (norms) {
      const auto ns = m.norms();
      if (w.layer_norms.size() != ns.size())
        throw std::invalid_argument("MlpWeights: " + std::to_string(w.layer_norms.size()) + " layer_norms, the " +
                                    (w.residual_style ? "residual" : "plain") + " MLP has " +
                                    std::to_string(ns.size()));
      for (size_t i = 0; i < ns.size(); ++i) {
        if (static_cast<int>(w.layer_norms[i].weight.size()) != ns[i]->width())
          throw std::invalid_argument("MlpWeights: layer_norms[" + std::to_string(i) + "] has width " +
                                      std::to_string(w.layer_norms[i].weight.size()) + ", expected " +
                                      std::to_string(ns[i]->width()));
        *ns[i] = LayerNorm<T>::from_weights(w.layer_norms[i]);
      }
    }
    return m;
  }

  // All linear layers in checkpoint order.
  std::vector<Linear<T>*> linears() {
    std::vector<Linear<T>*> v;
    if (residual_) {
      v.push_back(&hidden_[0]);
      for (auto& blk : blocks_) {
        v.push_back(&blk.l1);
        v.push_back(&blk.l2);
      }
    } else {
      for (auto& l : hidden_) v.push_back(&l);
    }
    v.push_back(&out_);
    return v;
  }
  // All LayerNorms in the order of MlpWeights.layer_norms (empty without use_layernorm).
  std::vector<LayerNorm<T>*> norms() {
    std::vector<LayerNorm<T>*> v;
    if (!norms_) return v;
    for (auto& blk : blocks_) {
      v.push_back(&blk.n1);
      v.push_back(&blk.n2);
    }
    for (auto& n : norms_list_) v.push_back(&n);
    return v;
  }

 private:
  Activation act_kind_ = Activation::kMish;
  bool residual_ = true;
  bool norms_ = false;
  std::vector<Linear<T>> hidden_;  // residual: only the first Linear(in, h)
  std::vector<Act<T>> acts_;       // plain only
  std::vector<LayerNorm<T>> norms_list_;  // plain with use_layernorm: one per hidden Linear
  std::vector<ResidualBlock<T>> blocks_;
  Linear<T> out_;
};

// Where the three inputs of a time-conditioned MLP go in its concatenated input.
enum class InputOrder {
  kActor,       // concat(x Ta*Da, temb d, obs To*Do): DPPO's DiffusionMLP (SPEC 2)
  kInnerValue,  // concat(obs To*Do, x_k Ta*Da, temb d): V_k (runtime/model.h CriticWeights)
};

// DPPO's DiffusionMLP (model/diffusion/mlp_diffusion.py): time embedding of the per-column
// time index t, concatenated with x and obs, through the MLP. forward() takes a batch with
// one t per column; backward(dout) takes dL/d(output) (for the actor dL/deps), accumulates
// every parameter gradient and optionally returns dL/dx and dL/dobs. With cond_mlp_dims
// [c_1, ..., c_n] (DPPO's observation encoder, actors only) the observation first passes a
// plain MLP Linear(obs, c_1) -> act -> ... -> Linear(c_{n-1}, c_n), no activation after the
// last, and its c_n outputs take the obs slot of the input.
template <typename T>
class DiffusionMlp {
 public:
  DiffusionMlp() = default;
  DiffusionMlp(int x_dim, int obs_dim, int time_dim, const std::vector<int>& mlp_dims, int out_dim,
               Activation act, bool residual_style, InputOrder order = InputOrder::kActor,
               bool use_layernorm = false, const std::vector<int>& cond_mlp_dims = {})
      : time_(time_dim), x_dim_(x_dim), obs_dim_(obs_dim), order_(order) {
    if (x_dim <= 0 || obs_dim <= 0) throw std::invalid_argument("DiffusionMlp: x_dim and obs_dim must be > 0");
    int cond_width = obs_dim;
    if (!cond_mlp_dims.empty()) {
      if (order != InputOrder::kActor) throw std::invalid_argument("DiffusionMlp: cond_mlp is for actors only");
      if (cond_mlp_dims.size() < 2)
        throw std::invalid_argument("DiffusionMlp: cond_mlp_dims needs at least two widths (a hidden and an output)");
      cond_ = Mlp<T>(obs_dim, std::vector<int>(cond_mlp_dims.begin(), cond_mlp_dims.end() - 1),
                     cond_mlp_dims.back(), act, false);
      has_cond_ = true;
      cond_width = cond_mlp_dims.back();
    }
    mlp_ = Mlp<T>(x_dim + time_dim + cond_width, mlp_dims, out_dim, act, residual_style, use_layernorm);
  }

  int x_dim() const { return x_dim_; }
  int obs_dim() const { return obs_dim_; }
  int time_dim() const { return time_.dim(); }
  int out_dim() const { return mlp_.out_dim(); }
  InputOrder order() const { return order_; }

  bool has_cond_mlp() const { return has_cond_; }

  // Init order: time_fc1, time_fc2, the encoder's layers, then the MLP's (DPPO's module
  // order; the checkpoint order of each part).
  void init_pytorch(PhiloxStream& rng) {
    time_.init_pytorch(rng);
    if (has_cond_) cond_.init_pytorch(rng);
    mlp_.init_pytorch(rng);
  }

  // x [x_dim x B], t (B entries, DDPM time index), obs [obs_dim x B] -> [out_dim x B].
  const Mat<T>& forward(const Mat<T>& x, const std::vector<int>& t, const Mat<T>& obs) {
    const Eigen::Index B = x.cols();
    if (x.rows() != x_dim_ || obs.rows() != obs_dim_ || obs.cols() != B ||
        static_cast<Eigen::Index>(t.size()) != B)
      throw std::invalid_argument("DiffusionMlp::forward: shapes x " + std::to_string(x.rows()) + "x" +
                                  std::to_string(B) + ", obs " + std::to_string(obs.rows()) + "x" +
                                  std::to_string(obs.cols()) + ", t " + std::to_string(t.size()) +
                                  " do not match x_dim " + std::to_string(x_dim_) + ", obs_dim " +
                                  std::to_string(obs_dim_));
    const Mat<T>& temb = time_.forward(t);
    const int d = time_.dim();
    const Mat<T>& cond = has_cond_ ? cond_.forward(obs) : obs;
    const int cw = static_cast<int>(cond.rows());
    in_.resize(x_dim_ + d + cw, B);
    if (order_ == InputOrder::kActor) {
      in_.topRows(x_dim_) = x;
      in_.middleRows(x_dim_, d) = temb;
      in_.bottomRows(cw) = cond;
    } else {
      in_.topRows(obs_dim_) = obs;
      in_.middleRows(obs_dim_, x_dim_) = x;
      in_.bottomRows(d) = temb;
    }
    return mlp_.forward(in_);
  }

  void backward(const Mat<T>& dout, Mat<T>* dx = nullptr, Mat<T>* dobs = nullptr) {
    const Mat<T>& din = mlp_.backward(dout);
    const int d = time_.dim();
    // The time rows are copied into a member (TimeMlp takes a whole matrix), which
    // reallocates only when the batch width changes.
    if (order_ == InputOrder::kActor) {
      dtemb_ = din.middleRows(x_dim_, d);
      if (dx) *dx = din.topRows(x_dim_);
      if (has_cond_) {
        dcond_ = din.bottomRows(cond_.out_dim());
        const Mat<T>& g = cond_.backward(dcond_);
        if (dobs) *dobs = g;
      } else if (dobs) {
        *dobs = din.bottomRows(obs_dim_);
      }
    } else {
      dtemb_ = din.bottomRows(d);
      if (dx) *dx = din.middleRows(obs_dim_, x_dim_);
      if (dobs) *dobs = din.topRows(obs_dim_);
    }
    time_.backward(dtemb_);
  }

  void zero_grad() {
    time_.zero_grad();
    if (has_cond_) cond_.zero_grad();
    mlp_.zero_grad();
  }
  void params(ParamList<T>& out, const std::string& prefix = "net") {
    time_.params(out, prefix + ".time");
    if (has_cond_) cond_.params(out, prefix + ".cond_mlp");
    mlp_.params(out, prefix + ".mlp");
  }
  ParamList<T> params() {
    ParamList<T> p;
    params(p);
    return p;
  }

  DiffusionMlpWeights to_weights() const {
    DiffusionMlpWeights w;
    w.time_dim = time_.dim();
    w.time_fc1 = time_.fc1.to_weights();
    w.time_fc2 = time_.fc2.to_weights();
    w.mlp = mlp_.to_weights();
    if (has_cond_) w.cond_mlp = cond_.to_weights();
    return w;
  }
  // x_dim and obs_dim are not stored in DiffusionMlpWeights (only their sum), so the caller
  // names them (from the checkpoint's Dimensions).
  static DiffusionMlp from_weights(const DiffusionMlpWeights& w, int x_dim, int obs_dim,
                                   InputOrder order = InputOrder::kActor) {
    DiffusionMlp n;
    n.time_ = TimeMlp<T>(w.time_dim);
    if (w.time_fc1.in != w.time_dim || w.time_fc1.out != 2 * w.time_dim || w.time_fc2.in != 2 * w.time_dim ||
        w.time_fc2.out != w.time_dim)
      throw std::invalid_argument("DiffusionMlpWeights: time MLP shapes do not match time_dim " +
                                  std::to_string(w.time_dim));
    n.time_.fc1 = Linear<T>::from_weights(w.time_fc1);
    n.time_.fc2 = Linear<T>::from_weights(w.time_fc2);
    n.mlp_ = Mlp<T>::from_weights(w.mlp);
    int cond_width = obs_dim;
    if (w.cond_mlp) {
      if (order != InputOrder::kActor)
        throw std::invalid_argument("DiffusionMlpWeights: cond_mlp is for actors only");
      if (w.cond_mlp->residual_style)
        throw std::invalid_argument("DiffusionMlpWeights: cond_mlp must be a plain MLP (residual_style false)");
      n.cond_ = Mlp<T>::from_weights(*w.cond_mlp);
      n.has_cond_ = true;
      if (n.cond_.in_dim() != obs_dim)
        throw std::invalid_argument("DiffusionMlpWeights: cond_mlp input width " + std::to_string(n.cond_.in_dim()) +
                                    " != obs_dim " + std::to_string(obs_dim));
      cond_width = n.cond_.out_dim();
    }
    if (n.mlp_.in_dim() != x_dim + w.time_dim + cond_width)
      throw std::invalid_argument("DiffusionMlpWeights: MLP input width " + std::to_string(n.mlp_.in_dim()) +
                                  " != x_dim + time_dim + (obs_dim or cond_mlp width) = " +
                                  std::to_string(x_dim + w.time_dim + cond_width));
    n.x_dim_ = x_dim;
    n.obs_dim_ = obs_dim;
    n.order_ = order;
    return n;
  }

  TimeMlp<T>& time_mlp() { return time_; }
  Mlp<T>& mlp() { return mlp_; }

 private:
  TimeMlp<T> time_;
  Mlp<T> cond_;  // observation encoder (has_cond_)
  Mlp<T> mlp_;
  bool has_cond_ = false;
  int x_dim_ = 0, obs_dim_ = 0;
  InputOrder order_ = InputOrder::kActor;
  Mat<T> in_, dtemb_, dcond_;
};

// Network hyperparameters under DPPO's key names (model.network.*).
// A constructor rather than an aggregate, so that the short forms {dims, time_dim, act,
// residual} stay valid as fields are added.
struct NetworkConfig {
  NetworkConfig(std::vector<int> dims = {512, 512, 512}, int time = 16, Activation act = Activation::kMish,
                bool residual = true, bool layernorm = false, std::vector<int> cond_dims = {})
      : mlp_dims(std::move(dims)), time_dim(time), activation_type(act), residual_style(residual),
        use_layernorm(layernorm), cond_mlp_dims(std::move(cond_dims)) {}
  std::vector<int> mlp_dims;
  int time_dim;
  Activation activation_type;
  bool residual_style;
  bool use_layernorm;
  std::vector<int> cond_mlp_dims;  // actors only; empty = no observation encoder
};

// The actor: eps prediction, x = chunk Ta*Da, obs = To*Do (SPEC 2), with the optional
// observation encoder (c.cond_mlp_dims).
template <typename T>
DiffusionMlp<T> make_actor(const Dimensions& d, const NetworkConfig& c) {
  const int x = d.horizon_steps * d.action_dim;
  return DiffusionMlp<T>(x, d.cond_steps * d.obs_dim, c.time_dim, c.mlp_dims, x, c.activation_type,
                         c.residual_style, InputOrder::kActor, c.use_layernorm, c.cond_mlp_dims);
}
// Outer critic V(s): obs -> 1.
template <typename T>
Mlp<T> make_value(const Dimensions& d, const NetworkConfig& c) {
  return Mlp<T>(d.cond_steps * d.obs_dim, c.mlp_dims, 1, c.activation_type, c.residual_style, c.use_layernorm);
}
// Q head: concat(obs, executed chunk Ta*Da) -> 1.
template <typename T>
Mlp<T> make_q_head(const Dimensions& d, const NetworkConfig& c) {
  return Mlp<T>(d.cond_steps * d.obs_dim + d.horizon_steps * d.action_dim, c.mlp_dims, 1, c.activation_type,
                c.residual_style, c.use_layernorm);
}
// Inner value V_k(s, x_k, k): concat(obs, x_k, temb(k)) -> 1; c.time_dim is 32 in the paper.
template <typename T>
DiffusionMlp<T> make_inner_value(const Dimensions& d, const NetworkConfig& c) {
  return DiffusionMlp<T>(d.horizon_steps * d.action_dim, d.cond_steps * d.obs_dim, c.time_dim, c.mlp_dims, 1,
                         c.activation_type, c.residual_style, InputOrder::kInnerValue, c.use_layernorm);
}

}  // namespace dia::nn
