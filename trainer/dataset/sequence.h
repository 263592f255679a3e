// Normalisation (SPEC 1) and DPPO-style chunk sampling over demonstrations
// (agent/dataset/sequence.py StitchedSequenceDataset; docs/DATASETS.md):
// - every episode of length L contributes the window starts s = 0 .. L - horizon_steps
//   (an episode shorter than horizon_steps contributes none: no padding of actions);
// - a sample is actions[s .. s+Ta-1] with observations obs[s-To+1 .. s], where indices
//   before the episode's first step repeat step 0 (DPPO's max(num_before_start - t, 0));
//   the most recent observation is last.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "runtime/model.h"
#include "runtime/normalization.h"
#include "trainer/dataset/robomimic_hdf5.h"
#include "trainer/nn/layers.h"

namespace dia::data {

// Per-dimension min/max over every step of every episode. Observation columns follow
// obs_keys (their widths concatenated in that order).
Normalization compute_normalization(const DemoSet& set, const std::vector<std::string>& obs_keys);

// SPEC 1 scaling, the runtime's own (runtime/normalization.h), so training data and the
// controller's observations are scaled identically.
using dia::normalize_value;

class ChunkDataset {
 public:
  struct Index {
    int64_t start;             // row of the first action in the stitched arrays
    int32_t num_before_start;  // steps of the same episode before start
  };

  // Normalises with `norm` (usually compute_normalization(set, obs_keys)). Throws
  // std::invalid_argument when a key is missing, Ta/To < 1, or no window fits.
  ChunkDataset(const DemoSet& set, const std::vector<std::string>& obs_keys, int horizon_steps, int cond_steps,
               const Normalization& norm);

  size_t size() const { return indices_.size(); }
  const std::vector<Index>& indices() const { return indices_; }
  int obs_dim() const { return obs_dim_; }
  int action_dim() const { return action_dim_; }
  int horizon_steps() const { return horizon_; }
  int cond_steps() const { return cond_; }

  // Fills actions [Ta*Da x B] (row a*Da + j = step a, dim j) and obs [To*Do x B] (row
  // k*Do + j = history slot k, oldest first) for the samples idx (B = idx.size()).
  void gather(const std::vector<uint32_t>& idx, nn::Mat<float>& actions, nn::Mat<float>& obs) const;

 private:
  std::vector<Index> indices_;
  std::vector<float> obs_;      // stitched, normalised, row-major [total x Do]
  std::vector<float> actions_;  // stitched, normalised, row-major [total x Da]
  int obs_dim_ = 0, action_dim_ = 0, horizon_ = 0, cond_ = 0;
};

}  // namespace dia::data
