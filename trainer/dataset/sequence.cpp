#include "trainer/dataset/sequence.h"

#include <limits>
#include <stdexcept>

namespace dia::data {
namespace {

// The obs keys to use: the given ones, or every key of the first episode (sorted, as the
// map orders them).
std::vector<std::string> resolve_keys(const DemoSet& set, const std::vector<std::string>& keys) {
  if (!keys.empty()) return keys;
  std::vector<std::string> out;
  if (!set.episodes.empty())
    for (const auto& kv : set.episodes.front().obs) out.push_back(kv.first);
  return out;
}

int obs_width_of(const DemoSet& set, const std::vector<std::string>& keys) {
  int w = 0;
  for (const auto& k : keys) {
    for (size_t e = 0; e < set.episodes.size(); ++e) {
      const auto& ep = set.episodes[e];
      const auto it = ep.obs_width.find(k);
      if (it == ep.obs_width.end() || !ep.obs.count(k))
        throw std::invalid_argument("demo_" + std::to_string(e) + ": observation key '" + k + "' missing");
      if (it->second != set.episodes.front().obs_width.at(k))
        throw std::invalid_argument("demo_" + std::to_string(e) + "/obs/" + k + ": width differs from demo_0");
    }
    w += set.episodes.front().obs_width.at(k);
  }
  return w;
}

// One step's observation row, keys concatenated in order.
void obs_row(const DemoEpisode& ep, const std::vector<std::string>& keys, int step, float* out) {
  for (const auto& k : keys) {
    const int w = ep.obs_width.at(k);
    const float* src = ep.obs.at(k).data() + static_cast<size_t>(step) * w;
    std::copy(src, src + w, out);
    out += w;
  }
}

}  // namespace

Normalization compute_normalization(const DemoSet& set, const std::vector<std::string>& obs_keys_in) {
  const auto keys = resolve_keys(set, obs_keys_in);
  const int Do = obs_width_of(set, keys);
  const int Da = set.action_dim;
  Normalization n;
  const float inf = std::numeric_limits<float>::infinity();
  n.obs_min.assign(Do, inf);
  n.obs_max.assign(Do, -inf);
  n.action_min.assign(Da, inf);
  n.action_max.assign(Da, -inf);
  std::vector<float> row(Do);
  bool any = false;
  for (const auto& ep : set.episodes) {
    for (int s = 0; s < ep.num_samples; ++s) {
      any = true;
      obs_row(ep, keys, s, row.data());
      for (int j = 0; j < Do; ++j) {
        n.obs_min[j] = std::min(n.obs_min[j], row[j]);
        n.obs_max[j] = std::max(n.obs_max[j], row[j]);
      }
      for (int j = 0; j < Da; ++j) {
        const float a = ep.actions[static_cast<size_t>(s) * Da + j];
        n.action_min[j] = std::min(n.action_min[j], a);
        n.action_max[j] = std::max(n.action_max[j], a);
      }
    }
  }
  if (!any) throw std::invalid_argument("compute_normalization: the dataset has no samples");
  return n;
}

ChunkDataset::ChunkDataset(const DemoSet& set, const std::vector<std::string>& obs_keys_in, int horizon_steps,
                           int cond_steps, const Normalization& norm)
    : horizon_(horizon_steps), cond_(cond_steps) {
  if (horizon_steps < 1 || cond_steps < 1)
    throw std::invalid_argument("ChunkDataset: horizon_steps and cond_steps must be >= 1");
  const auto keys = resolve_keys(set, obs_keys_in);
  obs_dim_ = obs_width_of(set, keys);
  action_dim_ = set.action_dim;
  if (obs_dim_ <= 0 || action_dim_ <= 0) throw std::invalid_argument("ChunkDataset: empty observation or action");
  if (static_cast<int>(norm.obs_min.size()) != obs_dim_ || static_cast<int>(norm.obs_max.size()) != obs_dim_ ||
      static_cast<int>(norm.action_min.size()) != action_dim_ ||
      static_cast<int>(norm.action_max.size()) != action_dim_)
    throw std::invalid_argument("ChunkDataset: normalisation widths do not match obs_dim " +
                                std::to_string(obs_dim_) + " / action_dim " + std::to_string(action_dim_));
  int64_t cur = 0;
  std::vector<float> row(obs_dim_);
  for (const auto& ep : set.episodes) {
    // DPPO make_indices: starts cur .. cur + L - Ta inclusive.
    for (int s = 0; s + horizon_steps <= ep.num_samples; ++s) indices_.push_back({cur + s, s});
    for (int s = 0; s < ep.num_samples; ++s) {
      obs_row(ep, keys, s, row.data());
      for (int j = 0; j < obs_dim_; ++j) obs_.push_back(normalize_value(row[j], norm.obs_min[j], norm.obs_max[j]));
      for (int j = 0; j < action_dim_; ++j)
        actions_.push_back(normalize_value(ep.actions[static_cast<size_t>(s) * action_dim_ + j], norm.action_min[j],
                                           norm.action_max[j]));
    }
    cur += ep.num_samples;
  }
  if (indices_.empty())
    throw std::invalid_argument("ChunkDataset: no episode has at least horizon_steps = " +
                                std::to_string(horizon_steps) + " steps");
}

void ChunkDataset::gather(const std::vector<uint32_t>& idx, nn::Mat<float>& actions, nn::Mat<float>& obs) const {
  const Eigen::Index B = static_cast<Eigen::Index>(idx.size());
  actions.resize(static_cast<Eigen::Index>(horizon_) * action_dim_, B);
  obs.resize(static_cast<Eigen::Index>(cond_) * obs_dim_, B);
  for (Eigen::Index c = 0; c < B; ++c) {
    const Index& ix = indices_.at(idx[c]);
    for (int a = 0; a < horizon_; ++a)
      for (int j = 0; j < action_dim_; ++j)
        actions(a * action_dim_ + j, c) = actions_[static_cast<size_t>(ix.start + a) * action_dim_ + j];
    // History slot k (0 = oldest) holds step start - (To-1-k), clamped to the episode's
    // first step (DPPO: states[max(num_before_start - t, 0)], most recent last).
    for (int k = 0; k < cond_; ++k) {
      const int back = std::min(cond_ - 1 - k, ix.num_before_start);
      const int64_t row = ix.start - back;
      for (int j = 0; j < obs_dim_; ++j) obs(k * obs_dim_ + j, c) = obs_[static_cast<size_t>(row) * obs_dim_ + j];
    }
  }
}

}  // namespace dia::data
