#include "trainer/config/network_config.h"

#include <vector>

namespace dia::config {

namespace {
constexpr Activation kAll[] = {Activation::kMish, Activation::kReLU, Activation::kELU,
                               Activation::kGELU, Activation::kTanh, Activation::kSoftplus};
}  // namespace

const char* activation_name(Activation a) {
  switch (a) {
    case Activation::kMish: return "Mish";
    case Activation::kReLU: return "ReLU";
    case Activation::kELU: return "ELU";
    case Activation::kGELU: return "GELU";
    case Activation::kTanh: return "Tanh";
    case Activation::kSoftplus: return "Softplus";
  }
  return "?";
}

nn::NetworkConfig read_network(Config& c, const std::string& prefix, const nn::NetworkConfig& def,
                               NetworkKeys keys) {
  nn::NetworkConfig n = def;
  const std::vector<int64_t> d(def.mlp_dims.begin(), def.mlp_dims.end());
  const auto dims = c.get_int_list(prefix + ".mlp_dims", d, Range::closed(1, 16384));
  n.mlp_dims.assign(dims.begin(), dims.end());
  std::vector<std::string> names;
  for (Activation a : kAll) names.push_back(activation_name(a));
  const std::string act = c.get_string(prefix + ".activation_type", activation_name(def.activation_type), names);
  for (Activation a : kAll)
    if (act == activation_name(a)) n.activation_type = a;
  n.residual_style = c.get_bool(prefix + ".residual_style", def.residual_style);
  n.use_layernorm = c.get_bool(prefix + ".use_layernorm", def.use_layernorm);
  if (n.residual_style) {
    for (int w : n.mlp_dims)
      if (w != n.mlp_dims[0]) c.fail(prefix + ".mlp_dims", "residual_style needs equal widths");
    if (n.mlp_dims.size() % 2 != 1)
      c.fail(prefix + ".mlp_dims", "residual_style needs an odd count (1 + 2 per block)");
  }
  if (keys.time_dim) {
    n.time_dim = static_cast<int>(c.get_int(prefix + ".time_dim", def.time_dim, Range::closed(4, 4096)));
    if (n.time_dim % 2 != 0)
      c.fail(prefix + ".time_dim", "must be even, got " + std::to_string(n.time_dim));
  }
  if (keys.cond_mlp && c.has(prefix + ".cond_mlp_dims")) {
    const auto cd = c.get_int_list(prefix + ".cond_mlp_dims", std::nullopt, Range::closed(1, 16384));
    if (cd.size() < 2)
      c.fail(prefix + ".cond_mlp_dims", "needs at least two widths (a hidden layer and the output)");
    n.cond_mlp_dims.assign(cd.begin(), cd.end());
  }
  c.ignore(prefix + "._target_");
  c.ignore(prefix + ".cond_dim");
  return n;
}

}  // namespace dia::config
