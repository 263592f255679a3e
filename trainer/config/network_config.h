// DPPO's network keys, read once for every network the trainer builds (the BC actor under
// model.network, the critics under model.critic and dia.*): mlp_dims, activation_type (the
// names of DPPO's activation_dict), residual_style, use_layernorm, and where the network
// has them time_dim and cond_mlp_dims (docs/TRAINER.md, "Networks").
#pragma once

#include <string>

#include "runtime/model.h"
#include "trainer/config/config.h"
#include "trainer/nn/networks.h"

namespace dia::config {

// DPPO's names: "Mish", "ReLU", "ELU", "GELU", "Tanh", "Softplus".
const char* activation_name(Activation a);

struct NetworkKeys {
  bool time_dim = false;  // a time-conditioned network (actor, V_k)
  bool cond_mlp = false;  // the actor's observation encoder (cond_mlp_dims)
};

// Reads the keys under `prefix` with `def` as every default, checks DPPO's shape rules
// (residual_style: equal widths, an odd count; time_dim even; cond_mlp_dims at least two
// widths) and ignores `_target_` and the `cond_dim` DPPO repeats there. Throws ConfigError
// naming the key and where its value came from (the file or a command-line override).
nn::NetworkConfig read_network(Config& c, const std::string& prefix, const nn::NetworkConfig& def,
                               NetworkKeys keys);

}  // namespace dia::config
