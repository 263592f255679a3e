// Demonstration datasets in robomimic's HDF5 layout (docs/DATASETS.md):
//   /data                      attrs: total (int, all steps), env_args (JSON string)
//   /data/demo_<i>             attrs: num_samples (int)
//   /data/demo_<i>/obs/<key>   float32 [num_samples, width]
//   /data/demo_<i>/actions     float32 [num_samples, action_dim]
//   /data/demo_<i>/rewards     float32 [num_samples]          (optional)
//   /data/demo_<i>/dones       uint8   [num_samples]          (optional)
// The tasks (models/) produce DemoSets in memory; only the trainer touches HDF5.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace dia::data {

// One episode, row-major: obs[key] holds num_samples * width floats.
struct DemoEpisode {
  std::map<std::string, std::vector<float>> obs;
  std::map<std::string, int> obs_width;
  std::vector<float> actions;  // num_samples * action_dim
  std::vector<float> rewards;  // num_samples, or empty
  std::vector<uint8_t> dones;  // num_samples, or empty
  int num_samples = 0;
};

struct DemoSet {
  std::string env_name;   // e.g. "avoid"
  std::string env_args;   // JSON text stored in /data attrs "env_args"
  int action_dim = 0;
  std::vector<DemoEpisode> episodes;  // written as demo_0, demo_1, ...
};

// Writes atomically (temporary file in the same directory, then rename). Throws
// std::runtime_error with a message naming the file on failure.
void write_robomimic_hdf5(const std::string& path, const DemoSet& set);

// Reads and validates every episode: the chosen obs keys exist, are float32 2-D with a
// consistent width, lengths agree with actions, values are finite. Throws
// std::runtime_error naming the demo and the field on any violation. An empty `keys`
// reads every obs key present.
DemoSet read_robomimic_hdf5(const std::string& path, const std::vector<std::string>& keys = {});

}  // namespace dia::data
