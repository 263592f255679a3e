// The networks of SPEC 2, assembled from trainer/nn/layers.h: DPPO's MLP / ResidualMLP
// (critics V(s), Q(s, chunk)) and DiffusionMLP (the actor; with another input order and a
// 1-wide output, the inner value V_k(s, x_k, k)). Each converts to and from the checkpoint
// structs of runtime/model.h and exposes a flat ParamList so one AdamW/EMA serves all.
#pragma once

#include <string>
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
// The output activation is identity.
template <typename T>
class Mlp {
 public:
  Mlp() = default;
  Mlp(int in, const std::vector<int>& mlp_dims, int out, Activation act, bool residual_style)
      : act_kind_(act), residual_(residual_style) {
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
      for (size_t i = 0; i < (mlp_dims.size() - 1) / 2; ++i) blocks_.emplace_back(h, act);
      out_ = Linear<T>(h, out);
    } else {
      int prev = in;
      for (int h : mlp_dims) {
        hidden_.emplace_back(prev, h);
        acts_.emplace_back(act);
        prev = h;
      }
      out_ = Linear<T>(prev, out);
    }
  }

  int in_dim() const { return hidden_.front().in(); }
  int out_dim() const { return out_.out(); }
  Activation activation() const { return act_kind_; }
  bool residual_style() const { return residual_; }

  // Layers initialised in the order of to_weights().layers.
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
    const Mat<T>* h = &acts_[0].forward_ref(hidden_[0].forward(x));
    for (size_t i = 1; i < hidden_.size(); ++i) h = &acts_[i].forward_ref(hidden_[i].forward_ref(*h));
    return out_.forward_ref(*h);
  }
  // dL/dx, a reference into the first layer's workspace (valid until the next backward).
  const Mat<T>& backward(const Mat<T>& dy) {
    const Mat<T>* g = &out_.backward(dy);
    if (residual_) {
      for (size_t i = blocks_.size(); i-- > 0;) g = &blocks_[i].backward(*g);
      return hidden_[0].backward(*g);
    }
    for (size_t i = hidden_.size(); i-- > 0;) g = &hidden_[i].backward(acts_[i].backward(*g));
    return *g;
  }
  void zero_grad() {  // per minibatch: no linears() vector (it would allocate)
    for (auto& l : hidden_) l.zero_grad();
    for (auto& blk : blocks_) blk.zero_grad();
    out_.zero_grad();
  }
  void params(ParamList<T>& out, const std::string& prefix = "mlp") {
    const auto ls = linears();
    for (size_t i = 0; i < ls.size(); ++i) ls[i]->params(out, prefix + ".layers." + std::to_string(i));
  }
  ParamList<T> params() {
    ParamList<T> p;
    params(p);
    return p;
  }

  // MlpWeights.layers: residual [first, block0.l1, block0.l2, ..., out]; plain [hidden..., out].
  MlpWeights to_weights() const {
    MlpWeights w;
    w.activation = act_kind_;
    w.residual_style = residual_;
    for (const auto* l : const_cast<Mlp*>(this)->linears()) w.layers.push_back(l->to_weights());
    return w;
  }
  static Mlp from_weights(const MlpWeights& w) {
    const size_t n = w.layers.size();
    if (n < 2) throw std::invalid_argument("MlpWeights: need at least 2 layers");
    // Schema-2 features (imported DPPO networks) the trainer's layers do not implement:
    // refused, so that training never silently runs a different network than the runtime.
    if (w.activation != Activation::kMish && w.activation != Activation::kReLU)
      throw std::invalid_argument("MlpWeights: activation " + std::to_string(static_cast<int>(w.activation)) +
                                  " is not trainable here (the trainer has Mish and ReLU; the runtime can run it)");
    if (!w.layer_norms.empty())
      throw std::invalid_argument("MlpWeights: layer_norms (DPPO's use_layernorm) are not trainable here "
                                  "(the runtime can run them)");
    std::vector<int> dims;
    for (size_t i = 0; i + 1 < n; ++i) dims.push_back(w.layers[i].out);
    Mlp m(w.layers.front().in, dims, w.layers.back().out, w.activation, w.residual_style);
    const auto ls = m.linears();
    for (size_t i = 0; i < n; ++i) {
      if (w.layers[i].in != ls[i]->in() || w.layers[i].out != ls[i]->out())
        throw std::invalid_argument("MlpWeights: layer " + std::to_string(i) + " has shape " +
                                    std::to_string(w.layers[i].out) + "x" + std::to_string(w.layers[i].in) +
                                    ", expected " + std::to_string(ls[i]->out()) + "x" +
                                    std::to_string(ls[i]->in()));
      *ls[i] = Linear<T>::from_weights(w.layers[i]);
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

 private:
  Activation act_kind_ = Activation::kMish;
  bool residual_ = true;
  std::vector<Linear<T>> hidden_;  // residual: only the first Linear(in, h)
  std::vector<Act<T>> acts_;       // plain only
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
// every parameter gradient and optionally returns dL/dx and dL/dobs.
template <typename T>
class DiffusionMlp {
 public:
  DiffusionMlp() = default;
  DiffusionMlp(int x_dim, int obs_dim, int time_dim, const std::vector<int>& mlp_dims, int out_dim,
               Activation act, bool residual_style, InputOrder order = InputOrder::kActor)
      : time_(time_dim), mlp_(x_dim + time_dim + obs_dim, mlp_dims, out_dim, act, residual_style),
        x_dim_(x_dim), obs_dim_(obs_dim), order_(order) {
    if (x_dim <= 0 || obs_dim <= 0) throw std::invalid_argument("DiffusionMlp: x_dim and obs_dim must be > 0");
  }

  int x_dim() const { return x_dim_; }
  int obs_dim() const { return obs_dim_; }
  int time_dim() const { return time_.dim(); }
  int out_dim() const { return mlp_.out_dim(); }
  InputOrder order() const { return order_; }

  // Init order: time_fc1, time_fc2, then the MLP's layers (the checkpoint order).
  void init_pytorch(PhiloxStream& rng) {
    time_.init_pytorch(rng);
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
    in_.resize(x_dim_ + d + obs_dim_, B);
    if (order_ == InputOrder::kActor) {
      in_.topRows(x_dim_) = x;
      in_.middleRows(x_dim_, d) = temb;
      in_.bottomRows(obs_dim_) = obs;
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
      if (dobs) *dobs = din.bottomRows(obs_dim_);
    } else {
      dtemb_ = din.bottomRows(d);
      if (dx) *dx = din.middleRows(obs_dim_, x_dim_);
      if (dobs) *dobs = din.topRows(obs_dim_);
    }
    time_.backward(dtemb_);
  }

  void zero_grad() {
    time_.zero_grad();
    mlp_.zero_grad();
  }
  void params(ParamList<T>& out, const std::string& prefix = "net") {
    time_.params(out, prefix + ".time");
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
    return w;
  }
  // x_dim and obs_dim are not stored in DiffusionMlpWeights (only their sum), so the caller
  // names them (from the checkpoint's Dimensions).
  static DiffusionMlp from_weights(const DiffusionMlpWeights& w, int x_dim, int obs_dim,
                                   InputOrder order = InputOrder::kActor) {
    if (w.cond_mlp)
      throw std::invalid_argument("DiffusionMlpWeights: cond_mlp (DPPO's observation encoder) is not trainable "
                                  "here (the runtime can run it)");
    DiffusionMlp n;
    n.time_ = TimeMlp<T>(w.time_dim);
    if (w.time_fc1.in != w.time_dim || w.time_fc1.out != 2 * w.time_dim || w.time_fc2.in != 2 * w.time_dim ||
        w.time_fc2.out != w.time_dim)
      throw std::invalid_argument("DiffusionMlpWeights: time MLP shapes do not match time_dim " +
                                  std::to_string(w.time_dim));
    n.time_.fc1 = Linear<T>::from_weights(w.time_fc1);
    n.time_.fc2 = Linear<T>::from_weights(w.time_fc2);
    n.mlp_ = Mlp<T>::from_weights(w.mlp);
    if (n.mlp_.in_dim() != x_dim + w.time_dim + obs_dim)
      throw std::invalid_argument("DiffusionMlpWeights: MLP input width " + std::to_string(n.mlp_.in_dim()) +
                                  " != x_dim + time_dim + obs_dim = " +
                                  std::to_string(x_dim + w.time_dim + obs_dim));
    n.x_dim_ = x_dim;
    n.obs_dim_ = obs_dim;
    n.order_ = order;
    return n;
  }

  TimeMlp<T>& time_mlp() { return time_; }
  Mlp<T>& mlp() { return mlp_; }

 private:
  TimeMlp<T> time_;
  Mlp<T> mlp_;
  int x_dim_ = 0, obs_dim_ = 0;
  InputOrder order_ = InputOrder::kActor;
  Mat<T> in_, dtemb_;
};

// Network hyperparameters under DPPO's key names (model.network.*).
struct NetworkConfig {
  std::vector<int> mlp_dims{512, 512, 512};
  int time_dim = 16;
  Activation activation_type = Activation::kMish;
  bool residual_style = true;
};

// The actor: eps prediction, x = chunk Ta*Da, obs = To*Do (SPEC 2).
template <typename T>
DiffusionMlp<T> make_actor(const Dimensions& d, const NetworkConfig& c) {
  const int x = d.horizon_steps * d.action_dim;
  return DiffusionMlp<T>(x, d.cond_steps * d.obs_dim, c.time_dim, c.mlp_dims, x, c.activation_type,
                         c.residual_style, InputOrder::kActor);
}
// Outer critic V(s): obs -> 1.
template <typename T>
Mlp<T> make_value(const Dimensions& d, const NetworkConfig& c) {
  return Mlp<T>(d.cond_steps * d.obs_dim, c.mlp_dims, 1, c.activation_type, c.residual_style);
}
// Q head: concat(obs, executed chunk Ta*Da) -> 1.
template <typename T>
Mlp<T> make_q_head(const Dimensions& d, const NetworkConfig& c) {
  return Mlp<T>(d.cond_steps * d.obs_dim + d.horizon_steps * d.action_dim, c.mlp_dims, 1, c.activation_type,
                c.residual_style);
}
// Inner value V_k(s, x_k, k): concat(obs, x_k, temb(k)) -> 1; c.time_dim is 32 in the paper.
template <typename T>
DiffusionMlp<T> make_inner_value(const Dimensions& d, const NetworkConfig& c) {
  return DiffusionMlp<T>(d.horizon_steps * d.action_dim, d.cond_steps * d.obs_dim, c.time_dim, c.mlp_dims, 1,
                         c.activation_type, c.residual_style, InputOrder::kInnerValue);
}

}  // namespace dia::nn
