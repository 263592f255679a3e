#include "trainer/bc/bc.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <stdexcept>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/ddpm.h"
#include "trainer/bc/bc_state.h"
#include "trainer/config/network_config.h"
#include "trainer/dataset/robomimic_hdf5.h"
#include "trainer/finetune/run_state.h"
#include "trainer/optim/adamw.h"
#include "trainer/optim/scheduler.h"

#ifndef DIA_VERSION_STRING
#define DIA_VERSION_STRING "0.0.0"
#endif

namespace dia::bc {
namespace {

using config::Config;
using config::ConfigError;
using config::read_network;
using config::Range;

bool is_interpolation(const Config& cfg, const std::string& key) {
  // DPPO files repeat top-level values through OmegaConf interpolations
  // ("${horizon_steps}"); those mirrors carry no information of their own.
  Config& c = const_cast<Config&>(cfg);
  if (!c.has(key)) return false;
  try {
    const std::string s = c.get_string(key, std::string());
    return s.find("${") != std::string::npos;
  } catch (const ConfigError&) {
    return false;  // not a scalar string: let the typed read report it
  }
}

// A key DPPO repeats in a sub-block (model.horizon_steps, train_dataset.cond_steps, ...):
// accepted when it is an interpolation or equals the top-level value.
void check_mirror_int(Config& cfg, const std::string& key, int64_t expected, const std::string& of) {
  if (!cfg.has(key)) {
    cfg.ignore(key);
    return;
  }
  if (is_interpolation(cfg, key)) return;
  const int64_t v = cfg.get_int(key);
  if (v != expected)
    throw ConfigError(cfg.source() + ": key '" + key + "' = " + std::to_string(v) + " disagrees with '" + of +
                      "' = " + std::to_string(expected));
}

std::string get_path(Config& cfg, const std::string& key, std::optional<std::string> def) {
  const std::string s = cfg.get_string(key, def);
  if (s.find("${") != std::string::npos)
    throw ConfigError(cfg.source() + ": key '" + key + "': interpolations like '" + s +
                      "' are not supported; give a plain path");
  return s;
}

std::string format_duration(double s) {
  if (!std::isfinite(s) || s < 0) s = 0;
  const long t = static_cast<long>(s + 0.5);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%02ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  return buf;
}

// Epoch progress on stderr: an in-place bar on a terminal, plain lines otherwise (logs).
class Progress {
 public:
  Progress(bool enabled, int64_t total, int64_t log_freq)
      : enabled_(enabled), tty_(isatty(fileno(stderr)) != 0), total_(total), log_freq_(std::max<int64_t>(1, log_freq)) {}
  void update(const EpochStats& s) {
    if (!enabled_) return;
    const double eta = s.seconds / static_cast<double>(s.epoch) * static_cast<double>(total_ - s.epoch);
    if (tty_) {
      const int width = 30;
      const int filled = static_cast<int>(width * s.epoch / std::max<int64_t>(1, total_));
      std::string bar(filled, '#');
      bar.resize(width, '.');
      std::fprintf(stderr, "\rpretrain [%s] epoch %lld/%lld  loss %.5f  lr %.2e  ETA %s ", bar.c_str(),
                   static_cast<long long>(s.epoch), static_cast<long long>(total_), s.loss, s.lr,
                   format_duration(eta).c_str());
      if (s.epoch == total_) std::fprintf(stderr, "\n");
    } else if (s.epoch % log_freq_ == 0 || s.epoch == total_ || s.epoch == 1) {
      std::fprintf(stderr, "pretrain epoch %lld/%lld loss %.6f lr %.3e elapsed %s ETA %s\n",
                   static_cast<long long>(s.epoch), static_cast<long long>(total_), s.loss, s.lr,
                   format_duration(s.seconds).c_str(), format_duration(eta).c_str());
    }
    std::fflush(stderr);
  }

 private:
  bool enabled_, tty_;
  int64_t total_, log_freq_;
};

}  // namespace

BcConfig load_bc_config(Config& cfg) {
  BcConfig c;
  // DPPO bookkeeping that means nothing here.
  for (const char* k : {"defaults", "hydra", "_target_", "wandb", "name", "device", "mode", "model._target_",
                        "model.network._target_", "model.device", "train_dataset._target_", "train_dataset.device"})
    cfg.ignore(k);
  const Range pos = Range::at_least(1);
  c.seed = static_cast<uint64_t>(cfg.get_int("seed", 42, Range::at_least(0)));
  c.env = cfg.get_string("env", std::string("unknown"));
  c.dims.obs_dim = static_cast<int32_t>(cfg.get_int("obs_dim", std::nullopt, pos));
  c.dims.action_dim = static_cast<int32_t>(cfg.get_int("action_dim", std::nullopt, pos));
  c.dims.horizon_steps = static_cast<int32_t>(cfg.get_int("horizon_steps", std::nullopt, pos));
  c.dims.cond_steps = static_cast<int32_t>(cfg.get_int("cond_steps", 1, pos));
  c.dims.act_steps = static_cast<int32_t>(
      cfg.get_int("act_steps", c.dims.horizon_steps, Range::closed(1, c.dims.horizon_steps)));
  c.denoising_steps = static_cast<int>(cfg.get_int("denoising_steps", std::nullopt, Range::closed(1, 10000)));
  check_mirror_int(cfg, "transition_dim", c.dims.action_dim, "action_dim");

  // model.*
  if (!cfg.get_bool("model.predict_epsilon", true))
    throw ConfigError(cfg.source() + ": key 'model.predict_epsilon': only epsilon prediction (true) is supported");
  c.denoised_clip_value = static_cast<float>(cfg.get_double("model.denoised_clip_value", 1.0, Range::positive()));
  c.randn_clip_value = static_cast<float>(cfg.get_double("model.randn_clip_value", 3.0, Range::positive()));
  if (auto v = cfg.get_optional_double("model.final_action_clip_value", Range::positive()))
    c.final_action_clip_value = static_cast<float>(*v);
  check_mirror_int(cfg, "model.horizon_steps", c.dims.horizon_steps, "horizon_steps");
  check_mirror_int(cfg, "model.obs_dim", c.dims.obs_dim, "obs_dim");
  check_mirror_int(cfg, "model.action_dim", c.dims.action_dim, "action_dim");
  check_mirror_int(cfg, "model.denoising_steps", c.denoising_steps, "denoising_steps");
  check_mirror_int(cfg, "model.network.horizon_steps", c.dims.horizon_steps, "horizon_steps");
  check_mirror_int(cfg, "model.network.transition_dim", c.dims.action_dim, "action_dim");
  check_mirror_int(cfg, "model.network.cond_dim", static_cast<int64_t>(c.dims.obs_dim) * c.dims.cond_steps,
                   "obs_dim * cond_steps");
  // DPPO's DiffusionMLP defaults: [256, 256], Mish, residual_style false.
  c.network = read_network(cfg, "model.network", nn::NetworkConfig({256, 256}, 16, Activation::kMish, false),
                           {true, true});
  if (cfg.has("model.network.out_activation_type") &&
      cfg.get_string("model.network.out_activation_type") != "Identity")
    throw ConfigError(cfg.source() + ": key 'model.network.out_activation_type': only Identity is supported");
  cfg.ignore("model.network.out_activation_type");

  // train.*
  c.n_epochs = cfg.get_int("train.n_epochs", std::nullopt, pos);
  c.batch_size = cfg.get_int("train.batch_size", std::nullopt, Range::closed(1, 1 << 20));
  c.learning_rate = cfg.get_double("train.learning_rate", std::nullopt, Range::positive());
  c.weight_decay = cfg.get_double("train.weight_decay", 0.0, Range::at_least(0));
  c.first_cycle_steps = cfg.get_int("train.lr_scheduler.first_cycle_steps", c.n_epochs, pos);
  c.warmup_steps = cfg.get_int("train.lr_scheduler.warmup_steps", 0, Range::closed(0, double(c.first_cycle_steps - 1)));
  c.min_lr = cfg.get_double("train.lr_scheduler.min_lr", c.learning_rate, Range::at_least(0));
  c.epoch_start_ema = cfg.get_int("train.epoch_start_ema", 20, Range::at_least(0));
  c.update_ema_freq = cfg.get_int("train.update_ema_freq", 10, pos);
  c.save_model_freq = cfg.get_int("train.save_model_freq", 0, Range::at_least(0));
  c.log_freq = cfg.get_int("train.log_freq", 1, pos);
  c.ema_decay = cfg.get_double("ema.decay", 0.995, Range::closed(0, 1));

  // Data: DPPO's top-level train_dataset_path, or train_dataset.dataset_path.
  std::string path = cfg.has("train_dataset_path") ? get_path(cfg, "train_dataset_path", std::nullopt) : "";
  if (cfg.has("train_dataset.dataset_path") && !is_interpolation(cfg, "train_dataset.dataset_path"))
    path = get_path(cfg, "train_dataset.dataset_path", std::nullopt);
  if (path.empty()) throw ConfigError(cfg.source() + ": key 'train_dataset_path': missing (required)");
  c.train_dataset_path = path;
  check_mirror_int(cfg, "train_dataset.horizon_steps", c.dims.horizon_steps, "horizon_steps");
  check_mirror_int(cfg, "train_dataset.cond_steps", c.dims.cond_steps, "cond_steps");
  c.obs_keys = cfg.get_string_list("train_dataset.obs_keys", std::vector<std::string>{});
  c.max_n_episodes = cfg.get_int("train_dataset.max_n_episodes", 0, Range::at_least(0));
  c.logdir = get_path(cfg, "logdir", "runs/" + c.env + "_pretrain");
  cfg.check_all_used();
  return c;
}

double bc_loss_step(nn::DiffusionMlp<float>& actor, const StepCoefficients& coef, int K, const nn::Mat<float>& x0,
                    const nn::Mat<float>& obs, PhiloxStream& rng, bool backward) {
  const Eigen::Index B = x0.cols(), n = x0.rows();
  // SPEC 3: t ~ U{0..K-1}, eps ~ N(0, I), x_t = sqrt(abar_t) x0 + sqrt(1 - abar_t) eps.
  std::vector<int> t(B);
  for (auto& ti : t) ti = static_cast<int>(rng.below(static_cast<uint32_t>(K)));
  nn::Mat<float> eps(n, B), xt(n, B);
  for (Eigen::Index c = 0; c < B; ++c)
    for (Eigen::Index i = 0; i < n; ++i) eps(i, c) = rng.normal();
  for (Eigen::Index c = 0; c < B; ++c)
    xt.col(c) = coef.sqrt_abar[t[c]] * x0.col(c) + coef.sqrt_one_minus_abar[t[c]] * eps.col(c);
  const nn::Mat<float>& pred = actor.forward(xt, t, obs);
  const nn::Mat<float> diff = pred - eps;
  const double count = static_cast<double>(n) * static_cast<double>(B);
  const double loss = static_cast<double>(diff.cast<double>().squaredNorm()) / count;  // F.mse_loss, 'mean'
  if (backward) actor.backward(diff * static_cast<float>(2.0 / count));
  return loss;
}

EmaStep ema_step(int64_t cnt_batch, int64_t epoch, const BcConfig& cfg) {
  if (cnt_batch % cfg.update_ema_freq != 0) return EmaStep::kNone;
  return epoch < cfg.epoch_start_ema ? EmaStep::kCopy : EmaStep::kAverage;
}

BcResult train_bc(const BcConfig& cfg, const data::ChunkDataset& dataset, const Normalization& norm,
                  const BcOptions& opt) {
  if (dataset.obs_dim() != cfg.dims.obs_dim || dataset.action_dim() != cfg.dims.action_dim ||
      dataset.horizon_steps() != cfg.dims.horizon_steps || dataset.cond_steps() != cfg.dims.cond_steps)
    throw std::invalid_argument("train_bc: dataset has obs_dim " + std::to_string(dataset.obs_dim()) +
                                ", action_dim " + std::to_string(dataset.action_dim()) + ", but the config says " +
                                std::to_string(cfg.dims.obs_dim) + ", " + std::to_string(cfg.dims.action_dim));
  BcResult res;
  PolicyModel& m = res.model;
  m.dims = cfg.dims;
  m.normalization = norm;
  fill_cosine_schedule(cfg.denoising_steps, m.ddpm);
  m.ddpm.ft_denoising_steps = cfg.denoising_steps;  // no fine-tuned steps yet; both actors are equal
  m.ddpm.denoised_clip_value = cfg.denoised_clip_value;
  m.ddpm.randn_clip_value = cfg.randn_clip_value;
  m.ddpm.final_action_clip_value = cfg.final_action_clip_value;
  m.metadata.task_name = cfg.env;
  m.metadata.config_text = opt.config_text;
  m.metadata.creator = std::string("dia ") + DIA_VERSION_STRING;
  const StepCoefficients coef = step_coefficients(m.ddpm);

  // Independent streams for initialisation, shuffling and the loss noise, so changing the
  // batch size does not change the initial weights (docs/RNG.md: trainer streams).
  PhiloxStream init_rng(cfg.seed, 0), shuffle_rng(cfg.seed, 1), noise_rng(cfg.seed, 2);
  nn::DiffusionMlp<float> actor = nn::make_actor<float>(cfg.dims, cfg.network);
  actor.init_pytorch(init_rng);
  const nn::ParamList<float> params = actor.params();
  optim::CosineAnnealingWarmupRestarts sched({cfg.first_cycle_steps, 1.0, cfg.learning_rate, cfg.min_lr,
                                              cfg.warmup_steps, 1.0});
  optim::AdamW adam(params, {sched.lr(), 0.9, 0.999, 1e-8, cfg.weight_decay});
  optim::Ema ema(params, cfg.ema_decay);  // DPPO reset_parameters(): ema := model at start
  std::ofstream csv;
  if (!opt.metrics_csv.empty()) {
    csv.open(opt.metrics_csv);
    if (!csv) throw std::runtime_error("cannot write metrics file '" + opt.metrics_csv + "'");
    csv << "epoch,loss,lr,seconds\n";
  }
  int64_t first_epoch = 1;
  int64_t cnt_batch = 0;  // optimiser steps so far, over all epochs (DPPO's cnt_batch)
  double seconds_before = 0;  // wall time of the epochs before a resume
  if (opt.resume) {  // continue exactly where the saved state left off (bc_state.h)
    const BcState& st = *opt.resume;
    if (st.epoch >= cfg.n_epochs)
      throw std::runtime_error("pretrain --resume: the saved state is at epoch " + std::to_string(st.epoch) +
                               ", nothing left of train.n_epochs " + std::to_string(cfg.n_epochs));
    if (st.weights.size() != static_cast<size_t>(nn::param_count(params)) || st.ema_shadow.size() != st.weights.size())
      throw std::runtime_error("pretrain --resume: the saved actor has " + std::to_string(st.weights.size()) +
                               " parameters, the config's " + std::to_string(nn::param_count(params)));
    size_t off = 0;
    for (const auto& p : params) {
      std::copy_n(st.weights.begin() + static_cast<std::ptrdiff_t>(off), p.size, p.value);
      off += static_cast<size_t>(p.size);
    }
    adam.set_state(st.adam);
    ema.set_shadow(st.ema_shadow);
    sched.set_state(st.sched);
    shuffle_rng.set_state(st.shuffle_rng);
    noise_rng.set_state(st.noise_rng);
    first_epoch = st.epoch + 1;
    cnt_batch = st.cnt_batch;
    for (size_t i = 0; i < st.rows.size(); i += 4) {
      const EpochStats e{static_cast<int64_t>(st.rows[i]), st.rows[i + 1], st.rows[i + 2], st.rows[i + 3]};
      res.epochs.push_back(e);
      if (csv.is_open()) csv << e.epoch << "," << e.loss << "," << e.lr << "," << e.seconds << "\n";
    }
    if (!res.epochs.empty()) seconds_before = res.epochs.back().seconds;
  }
  auto save_state = [&](int64_t epoch, const std::filesystem::path& dir) {
    BcState st;
    st.epoch = epoch;
    st.cnt_batch = cnt_batch;
    st.shuffle_rng = shuffle_rng.state();
    st.noise_rng = noise_rng.state();
    for (const auto& p : params) st.weights.insert(st.weights.end(), p.value, p.value + p.size);
    st.adam = adam.state();
    st.ema_shadow = ema.shadow();
    st.sched = sched.state();
    for (const auto& e : res.epochs) st.rows.insert(st.rows.end(), {static_cast<double>(e.epoch), e.loss, e.lr, e.seconds});
    finetune::write_file_atomic_bytes((dir / bc_state_file(epoch)).string(), encode_bc_state(st));
    // The pointer last: a crash before it leaves the previous state in charge.
    finetune::write_text_atomic((dir / "latest").string(), std::to_string(epoch) + "\n");
  };
  auto save = [&](const std::string& path) {
    nn::DiffusionMlp<float> ema_actor = actor;
    ema.copy_to(ema_actor.params());
    m.actor_pretrained = ema_actor.to_weights();
    m.actor_finetuned = m.actor_pretrained;
    if (!path.empty()) checkpoint::write_file_atomic(path, m);
  };

  Progress progress(opt.progress, cfg.n_epochs, cfg.log_freq);
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<uint32_t> perm(dataset.size()), batch;
  nn::Mat<float> x0, obs;
  for (int64_t epoch = first_epoch; epoch <= cfg.n_epochs; ++epoch) {
    // Shuffle (Fisher-Yates; DataLoader shuffle=True, last partial batch kept).
    std::iota(perm.begin(), perm.end(), 0u);
    for (size_t i = perm.size(); i > 1; --i) std::swap(perm[i - 1], perm[shuffle_rng.below(static_cast<uint32_t>(i))]);
    const double lr = sched.lr();
    adam.set_lr(lr);
    double loss_sum = 0.0;
    int64_t n_batches = 0;
    for (size_t b = 0; b < perm.size(); b += static_cast<size_t>(cfg.batch_size)) {
      batch.assign(perm.begin() + b, perm.begin() + std::min(perm.size(), b + static_cast<size_t>(cfg.batch_size)));
      dataset.gather(batch, x0, obs);
      adam.zero_grad();
      const double loss = bc_loss_step(actor, coef, cfg.denoising_steps, x0, obs, noise_rng, true);
      if (!std::isfinite(loss))
        throw std::runtime_error("pretrain: non-finite loss at epoch " + std::to_string(epoch) +
                                 "; lower train.learning_rate");
      adam.step();
      switch (ema_step(cnt_batch, epoch, cfg)) {  // SPEC 3: the EMA cadence counts minibatches
        case EmaStep::kCopy: ema.reset(params); break;
        case EmaStep::kAverage: ema.update(params); break;
        case EmaStep::kNone: break;
      }
      ++cnt_batch;
      loss_sum += loss;
      ++n_batches;
    }
    sched.step();
    EpochStats s{epoch, loss_sum / static_cast<double>(n_batches), lr,
                 seconds_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()};
    res.epochs.push_back(s);
    if (csv.is_open()) {
      csv << s.epoch << "," << s.loss << "," << s.lr << "," << s.seconds << "\n";
      csv.flush();
    }
    if (!opt.checkpoint_path.empty() && cfg.save_model_freq > 0 && epoch % cfg.save_model_freq == 0 &&
        epoch != cfg.n_epochs) {
      const std::filesystem::path p(opt.checkpoint_path);
      save((p.parent_path() / ("state_" + std::to_string(epoch) + ".dia")).string());
      save_state(epoch, p.parent_path());
    }
    progress.update(s);
    if (opt.on_epoch) opt.on_epoch(s);
  }
  save(opt.checkpoint_path);
  return res;
}

BcResult run_pretrain(const BcConfig& cfg, const std::string& config_text, std::string* checkpoint_path,
                      bool progress, const BcState* resume) {
  data::DemoSet set = data::read_robomimic_hdf5(cfg.train_dataset_path, cfg.obs_keys);
  if (cfg.max_n_episodes > 0 && set.episodes.size() > static_cast<size_t>(cfg.max_n_episodes))
    set.episodes.resize(static_cast<size_t>(cfg.max_n_episodes));  // DPPO: the first max_n_episodes
  const Normalization norm = data::compute_normalization(set, cfg.obs_keys);
  const data::ChunkDataset ds(set, cfg.obs_keys, cfg.dims.horizon_steps, cfg.dims.cond_steps, norm);
  if (ds.obs_dim() != cfg.dims.obs_dim)
    throw std::runtime_error(cfg.train_dataset_path + ": observations are " + std::to_string(ds.obs_dim()) +
                             " wide (keys concatenated), config obs_dim is " + std::to_string(cfg.dims.obs_dim));
  if (ds.action_dim() != cfg.dims.action_dim)
    throw std::runtime_error(cfg.train_dataset_path + ": actions are " + std::to_string(ds.action_dim()) +
                             " wide, config action_dim is " + std::to_string(cfg.dims.action_dim));
  std::filesystem::create_directories(std::filesystem::path(cfg.logdir) / "checkpoint");
  if (!resume) finetune::write_text_atomic((std::filesystem::path(cfg.logdir) / "config.yaml").string(), config_text);
  BcOptions opt;
  opt.resume = resume;
  opt.metrics_csv = (std::filesystem::path(cfg.logdir) / "metrics.csv").string();
  opt.checkpoint_path = (std::filesystem::path(cfg.logdir) / "checkpoint" / "final.dia").string();
  opt.config_text = config_text;
  opt.progress = progress;
  std::fprintf(stderr, "dia pretrain: %zu demos, %zu chunks, actor %s, %lld epochs, batch %lld -> %s\n",
               set.episodes.size(), ds.size(), cfg.network.residual_style ? "residual" : "mlp",
               static_cast<long long>(cfg.n_epochs), static_cast<long long>(cfg.batch_size),
               opt.checkpoint_path.c_str());
  BcResult r = train_bc(cfg, ds, norm, opt);
  if (checkpoint_path) *checkpoint_path = opt.checkpoint_path;
  return r;
}

BcResult resume_pretrain(const std::string& run_dir, std::string* checkpoint_path, bool progress) {
  const std::filesystem::path dir(run_dir), ck = dir / "checkpoint";
  std::ifstream lf(ck / "latest");
  int64_t epoch = 0;
  if (!(lf >> epoch))
    throw std::runtime_error(run_dir + ": no checkpoint/latest (nothing to resume; was train.save_model_freq > 0?)");
  const auto text_bytes = finetune::read_file_bytes((dir / "config.yaml").string());
  const std::string text(text_bytes.begin(), text_bytes.end());
  config::Config c = config::Config::from_string(text, {}, (dir / "config.yaml").string());
  BcConfig cfg = load_bc_config(c);
  cfg.logdir = run_dir;
  const BcState st = decode_bc_state(finetune::read_file_bytes((ck / bc_state_file(epoch)).string()));
  if (st.epoch != epoch) throw std::runtime_error(run_dir + ": checkpoint/latest and the BC state disagree");
  std::fprintf(stderr, "dia pretrain: resuming %s after epoch %lld of %lld\n", run_dir.c_str(),
               static_cast<long long>(epoch), static_cast<long long>(cfg.n_epochs));
  return run_pretrain(cfg, text, checkpoint_path, progress, &st);
}

}  // namespace dia::bc
