// `dia import-dppo state_N.pt --config config.yaml --normalization normalization.npz --out
// policy.dia`: a DPPO checkpoint as a .dia file the runtime loads (docs/IMPORT_DPPO.md).
// DPPO saves with torch.save, so a Python tool reads it (scripts/import_dppo.py, compiled
// into the program and run with the system python3 and Debian's python3-torch; the runtime
// never needs torch). The tool maps DPPO's parameter names and Hydra keys onto dia's model
// and hands it over as a small text description plus raw float32 weights; this side
// parses that strictly, builds the PolicyModel (with DPPO's float32 DDPM schedule arrays),
// validates it and writes it with the atomic checkpoint writer.

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "dia.h"
#include "runtime/checkpoint/checkpoint.h"
#include "trainer/cli/commands.h"
#include "trainer/cli/output_path.h"
#include "trainer/cli/numeric_options.h"
#include "trainer/cli/python_tool.h"

namespace dia::cli::embedded {
extern const char* const kImportDppoPy;  // scripts/import_dppo.py
}

namespace dia::cli {
namespace {

struct ImportArgs {
  std::string checkpoint, config, normalization, out, weights = "auto", python;
  int act_steps = 0;
  bool no_critic = false;
};

std::string read_text(const std::string& path, const char* what) {
  std::ifstream f(path, std::ios::binary);
  if (!f)
    throw std::runtime_error(std::string("import-dppo: cannot read the ") + what + " " + path);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

// The tool's description (scripts/import_dppo.py documents it). Every malformed line is an
// error naming its line number; offsets are checked against weights.bin.
class Reader {
 public:
  Reader(const std::string& text_path, const std::string& blob_path) : f_(text_path) {
    if (!f_) throw std::runtime_error("import-dppo: the reader wrote no output");
    const std::string b = read_text(blob_path, "tool output");
    if (b.size() % sizeof(float) != 0) fail("weights.bin is not a whole number of floats");
    blob_.resize(b.size() / sizeof(float));
    if (!b.empty()) std::memcpy(blob_.data(), b.data(), b.size());
  }

  [[noreturn]] void fail(const std::string& why) const {
    throw std::runtime_error("import-dppo: reader output line " + std::to_string(ln_) + ": " + why);
  }
  // Next line split at spaces; `tag` must be its first word.
  std::istringstream expect(const std::string& tag) {
    if (!std::getline(f_, line_)) fail("ends early, expected '" + tag + "'");
    ++ln_;
    std::istringstream s(line_);
    std::string t;
    s >> t;
    if (t != tag) fail("expected '" + tag + "', got '" + t + "'");
    return s;
  }
  std::string peek_tag() {
    const auto pos = f_.tellg();
    std::string l;
    if (!std::getline(f_, l)) return "";
    f_.seekg(pos);
    std::istringstream s(l);
    std::string t;
    s >> t;
    return t;
  }
  std::string rest(std::istringstream& s) {
    std::string r;
    std::getline(s >> std::ws, r);
    return r;
  }
  template <typename T>
  T get(std::istringstream& s, const char* what) {
    T v{};
    if (!(s >> v)) fail(std::string("expected ") + what);
    return v;
  }
  void name(std::istringstream& s, const std::string& want) {
    const std::string n = get<std::string>(s, "a name");
    if (n != want) fail("expected '" + want + "', got '" + n + "'");
  }
  std::vector<float> floats(size_t offset, size_t count) const {
    if (offset > blob_.size() || count > blob_.size() - offset) fail("offset past weights.bin");
    return std::vector<float>(blob_.begin() + static_cast<std::ptrdiff_t>(offset),
                              blob_.begin() + static_cast<std::ptrdiff_t>(offset + count));
  }

  LinearWeights linear(const std::string& want) {
    auto s = expect("linear");
    name(s, want);
    LinearWeights l;
    l.out = get<int32_t>(s, "out");
    l.in = get<int32_t>(s, "in");
    if (l.out < 1 || l.in < 1) fail("bad Linear shape");
    const auto wo = get<size_t>(s, "weight offset");
    const auto bo = get<size_t>(s, "bias offset");
    l.weight = floats(wo, static_cast<size_t>(l.out) * static_cast<size_t>(l.in));
    l.bias = floats(bo, static_cast<size_t>(l.out));
    return l;
  }

  MlpWeights mlp(const std::string& want) {
    auto s = expect("mlp");
    name(s, want);
    MlpWeights m;
    const int act = get<int>(s, "activation");
    if (act < 0 || act > static_cast<int>(kLastActivation)) fail("unknown activation");
    m.activation = static_cast<Activation>(act);
    m.residual_style = get<int>(s, "residual flag") != 0;
    const int layers = get<int>(s, "layer count"), norms = get<int>(s, "norm count");
    if (layers < 1 || layers > checkpoint::Limits::kMaxLayers || norms < 0 || norms > layers)
      fail("bad layer or norm count");
    for (int i = 0; i < layers; ++i)
      m.layers.push_back(linear(want + ".layers[" + std::to_string(i) + "]"));
    for (int i = 0; i < norms; ++i) {
      auto n = expect("norm");
      name(n, want + ".layer_norms[" + std::to_string(i) + "]");
      LayerNormWeights ln;
      const auto width = get<size_t>(n, "width");
      ln.eps = get<float>(n, "eps");
      const auto wo = get<size_t>(n, "weight offset");
      const auto bo = get<size_t>(n, "bias offset");
      ln.weight = floats(wo, width);
      ln.bias = floats(bo, width);
      m.layer_norms.push_back(std::move(ln));
    }
    return m;
  }

  DiffusionMlpWeights actor(const std::string& want) {
    auto s = expect("dmlp");
    name(s, want);
    DiffusionMlpWeights a;
    a.time_dim = get<int32_t>(s, "time_dim");
    a.time_fc1 = linear(want + ".time_fc1");
    a.time_fc2 = linear(want + ".time_fc2");
    if (peek_mlp_name() == want + ".cond_mlp") a.cond_mlp = mlp(want + ".cond_mlp");
    a.mlp = mlp(want + ".mlp");
    return a;
  }

  std::string peek_mlp_name() {
    const auto pos = f_.tellg();
    std::string l;
    if (!std::getline(f_, l)) return "";
    f_.seekg(pos);
    std::istringstream s(l);
    std::string t, n;
    s >> t >> n;
    return t == "mlp" ? n : "";
  }

 private:
  std::ifstream f_;
  std::string line_;
  int ln_ = 0;
  std::vector<float> blob_;
};

PolicyModel parse_model(const std::string& text, const std::string& blob, std::string* source) {
  Reader r(text, blob);
  {
    auto s = r.expect("dia-dppo");
    if (r.get<int>(s, "format version") != 1) r.fail("unknown format version");
  }
  {
    auto s = r.expect("source");
    *source = r.rest(s);
  }
  PolicyModel m;
  {
    auto s = r.expect("task");
    m.metadata.task_name = r.rest(s);
  }
  {
    auto s = r.expect("dims");
    Dimensions& d = m.dims;
    d.obs_dim = r.get<int32_t>(s, "obs_dim");
    d.action_dim = r.get<int32_t>(s, "action_dim");
    d.horizon_steps = r.get<int32_t>(s, "horizon_steps");
    d.act_steps = r.get<int32_t>(s, "act_steps");
    d.cond_steps = r.get<int32_t>(s, "cond_steps");
  }
  {
    auto s = r.expect("ddpm");
    DdpmConstants& q = m.ddpm;
    const int K = r.get<int>(s, "K");
    if (K < 1 || K > checkpoint::Limits::kMaxDenoisingSteps) r.fail("K out of range");
    q.denoising_steps = K;
    q.ft_denoising_steps = r.get<int32_t>(s, "K_ft");
    q.denoised_clip_value = r.get<float>(s, "denoised_clip_value");
    q.randn_clip_value = r.get<float>(s, "randn_clip_value");
    const std::string fc = r.get<std::string>(s, "final_action_clip_value");
    if (fc != "none") {
      char* e = nullptr;
      const float v = std::strtof(fc.c_str(), &e);
      if (e == fc.c_str() || *e != '\0') r.fail("bad final_action_clip_value");
      q.final_action_clip_value = v;
    }
    q.min_sampling_denoising_std = r.get<float>(s, "min_sampling_denoising_std");
    q.min_logprob_denoising_std = r.get<float>(s, "min_logprob_denoising_std");
  }
  {
    auto s = r.expect("obs_scaling");
    if (r.get<std::string>(s, "scaling") != "dppo") r.fail("unknown obs_scaling");
    m.normalization.obs_scaling = ObsScaling::kDppoEpsilon;
  }
  // The schedule as DPPO computes it in float32 (the tool documents why it is stored).
  for (auto* arr : {&m.ddpm.betas, &m.ddpm.alphas_cumprod, &m.ddpm.alphas_cumprod_prev}) {
    const char* key = arr == &m.ddpm.betas            ? "ddpm.betas"
                      : arr == &m.ddpm.alphas_cumprod ? "ddpm.alphas_cumprod"
                                                      : "ddpm.alphas_cumprod_prev";
    auto s = r.expect("array");
    r.name(s, key);
    const auto count = r.get<size_t>(s, "count");
    if (count != static_cast<size_t>(m.ddpm.denoising_steps))
      r.fail(std::string(key) + ": expected K values");
    *arr = r.floats(r.get<size_t>(s, "offset"), count);
  }
  for (const char* key : {"obs_min", "obs_max", "action_min", "action_max"}) {
    auto s = r.expect("array");
    r.name(s, std::string("normalization.") + key);
    const auto count = r.get<size_t>(s, "count");
    const auto off = r.get<size_t>(s, "offset");
    std::vector<float> v = r.floats(off, count);
    Normalization& n = m.normalization;
    (std::strcmp(key, "obs_min") == 0      ? n.obs_min
     : std::strcmp(key, "obs_max") == 0    ? n.obs_max
     : std::strcmp(key, "action_min") == 0 ? n.action_min
                                           : n.action_max) = std::move(v);
  }
  m.actor_pretrained = r.actor("actor_pretrained");
  m.actor_finetuned = r.actor("actor_finetuned");
  if (r.peek_tag() == "mlp") {
    m.critics.emplace();
    m.critics->value = r.mlp("critics.value");
  }
  r.expect("end");
  return m;
}

void run_import(const ImportArgs& a) {
  for (const auto* p : {&a.checkpoint, &a.config, &a.normalization})
    if (!std::filesystem::is_regular_file(*p))
      throw std::invalid_argument("import-dppo: " + *p + ": not a file");
  if (a.weights != "auto" && a.weights != "ema" && a.weights != "model")
    throw std::invalid_argument("import-dppo: --weights must be auto, ema or model");
  prepare_output_file("--out", a.out);  // before the converter runs (output_path.h)
  const PythonTool tool("import-dppo", embedded::kImportDppoPy, "import_dppo.py");
  const std::string outdir = (tool.dir() / "out").string();
  std::vector<std::string> args = {a.checkpoint, "--config",  a.config,   "--normalization", a.normalization,
                                   "--out",      outdir,      "--weights", a.weights};
  if (a.act_steps > 0) {
    args.push_back("--act-steps");
    args.push_back(std::to_string(a.act_steps));
  }
  if (a.no_critic) args.push_back("--no-critic");
  tool.run(a.python, args);
  std::string source;
  PolicyModel m = parse_model(outdir + "/model.txt", outdir + "/weights.bin", &source);
  m.metadata.config_text = read_text(a.config, "config");
  m.metadata.creator = std::string("dia ") + dia_version_string() + " import-dppo";
  std::string error;
  if (!checkpoint::validate(m, &error))
    throw std::runtime_error("import-dppo: the converted model is not valid: " + error);
  checkpoint::write_file_atomic(a.out, m);
  const auto& p = m.actor_pretrained;
  std::printf("dia import-dppo: %s -> %s\n", a.checkpoint.c_str(), a.out.c_str());
  std::printf("  %s\n", source.c_str());
  std::printf("  obs %d x %d, action %d x %d (act %d), K %d, K_ft %d, time_dim %d, %s\n",
              m.dims.cond_steps, m.dims.obs_dim, m.dims.horizon_steps, m.dims.action_dim,
              m.dims.act_steps, m.ddpm.denoising_steps, m.ddpm.ft_denoising_steps, p.time_dim,
              p.mlp.residual_style ? "residual MLP" : "MLP");
  std::printf("  mlp layers %zu%s%s%s\n", p.mlp.layers.size(),
              p.mlp.layer_norms.empty() ? "" : ", LayerNorm",
              p.cond_mlp ? ", observation encoder (cond_mlp)" : "",
              m.critics ? ", critic V(s)" : "");
}

}  // namespace

void add_import_dppo_command(CLI::App& app) {
  auto args = std::make_shared<ImportArgs>();
  args->python = default_python();
  auto* cmd = app.add_subcommand(
      "import-dppo",
      "Convert a DPPO checkpoint (state_N.pt + Hydra config + normalization.npz) to .dia");
  cmd->add_option("checkpoint", args->checkpoint, "DPPO state_N.pt (pre-training or fine-tuning)")
      ->required();
  cmd->add_option("--config", args->config, "the run's Hydra YAML (.hydra/config.yaml)")
      ->required();
  cmd->add_option("--normalization", args->normalization,
                  "normalization.npz (obs_min, obs_max, action_min, action_max)")
      ->required();
  cmd->add_option("--out", args->out, "output .dia file (written atomically)")->required();
  cmd->add_option("--weights", args->weights,
                  "pre-training weights: auto (ema when present, as DPPO), ema or model");
  cmd->add_option(
      "--act-steps", args->act_steps,
      "executed prefix of the chunk (default: the config's act_steps, else horizon_steps)")
      ->check(positive_int());
  cmd->add_flag("--no-critic", args->no_critic, "do not import a fine-tuned run's critic");
  cmd->add_option("--python", args->python,
                  "Python 3 with torch, numpy and yaml (default $DIA_PYTHON or " DIA_PYTHON ")");
  cmd->callback([args] { run_import(*args); });
}

}  // namespace dia::cli
