// Behaviour cloning end to end: the loss falls, the trainer's forward equals the runtime's
// on the saved checkpoint, a two-mode dataset gives a two-mode policy, and `dia pretrain`'s
// path (config -> HDF5 -> checkpoint + metrics) works, with the shipped configs valid.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/policy.h"
#include "trainer/bc/bc.h"
#include "trainer/config/config.h"
#include "trainer/dataset/robomimic_hdf5.h"
#include "trainer/dataset/sequence.h"
#include "bc_test_util.h"

#ifndef DIA_SOURCE_DIR
#define DIA_SOURCE_DIR "."
#endif

namespace dia::test {
namespace {

std::filesystem::path tmp_dir() {
  const auto d = std::filesystem::temp_directory_path() / ("dia_test_bc_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d;
}

bc::BcConfig small_config() {
  bc::BcConfig c;
  c.dims.obs_dim = 2;
  c.dims.action_dim = 1;
  c.dims.horizon_steps = 2;
  c.dims.act_steps = 2;
  c.dims.cond_steps = 1;
  c.denoising_steps = 20;
  c.network = {{64, 64, 64}, 16, Activation::kMish, true};
  c.n_epochs = 40;
  c.batch_size = 64;
  c.learning_rate = 1e-3;
  c.weight_decay = 1e-6;
  c.first_cycle_steps = 40;
  c.warmup_steps = 2;
  c.min_lr = 1e-4;
  c.epoch_start_ema = 5;
  c.update_ema_freq = 1;
  c.ema_decay = 0.9;
  c.seed = 1;
  c.env = "synthetic";
  return c;
}


TEST(Bc, LossFallsClearly) {
  const bc::BcConfig cfg = small_config();
  const data::DemoSet set = deterministic_set(8, 64, 3);
  const Normalization norm = data::compute_normalization(set, {});
  const data::ChunkDataset ds(set, {}, cfg.dims.horizon_steps, cfg.dims.cond_steps, norm);
  bc::BcOptions opt;
  opt.progress = false;
  const bc::BcResult r = bc::train_bc(cfg, ds, norm, opt);
  ASSERT_EQ(r.epochs.size(), static_cast<size_t>(cfg.n_epochs));
  const double first = r.epochs.front().loss, last = r.epochs.back().loss;
  EXPECT_GT(first, 0.3);  // untrained eps prediction is ~ unit-variance error
  EXPECT_LT(last, 0.5 * first) << "first " << first << " last " << last;
  // The schedule ran as configured: epoch 1 at min_lr (DPPO's init), peak after warmup.
  EXPECT_DOUBLE_EQ(r.epochs[0].lr, cfg.min_lr);
  EXPECT_NEAR(r.epochs[2].lr, cfg.learning_rate, 1e-12);
  // Shipped actors are the EMA, both the same.
  EXPECT_TRUE(checkpoint::validate(r.model, nullptr));
  EXPECT_EQ(r.model.actor_pretrained.mlp.layers[0].weight, r.model.actor_finetuned.mlp.layers[0].weight);
}

TEST(Bc, EmaCadenceCountsMinibatches) {
  // SPEC 3 / DPPO: the EMA moves after optimiser steps 0, f, 2f, ... (0-based, counted over
  // all epochs), copying while the 1-based epoch < epoch_start_ema. The first version
  // counted epochs instead, so a short run never moved its EMA at all.
  bc::BcConfig c = small_config();
  c.update_ema_freq = 10;
  c.epoch_start_ema = 20;
  EXPECT_EQ(bc::ema_step(0, 1, c), bc::EmaStep::kCopy);
  EXPECT_EQ(bc::ema_step(1, 1, c), bc::EmaStep::kNone);
  EXPECT_EQ(bc::ema_step(9, 1, c), bc::EmaStep::kNone);
  EXPECT_EQ(bc::ema_step(10, 1, c), bc::EmaStep::kCopy);
  EXPECT_EQ(bc::ema_step(190, 19, c), bc::EmaStep::kCopy);
  EXPECT_EQ(bc::ema_step(200, 20, c), bc::EmaStep::kAverage);
  EXPECT_EQ(bc::ema_step(205, 20, c), bc::EmaStep::kNone);
}

TEST(Bc, EmaMovesWithinOneEpoch) {
  // One epoch of 8 minibatches with update_ema_freq 10 > n_epochs: the EMA still copies the
  // weights after the first step, so the shipped actor is trained, not the initial weights.
  bc::BcConfig cfg = small_config();
  cfg.n_epochs = 1;
  cfg.first_cycle_steps = 1;
  cfg.warmup_steps = 0;
  cfg.update_ema_freq = 10;
  cfg.epoch_start_ema = 20;
  const data::DemoSet set = deterministic_set(8, 64, 3);
  const Normalization norm = data::compute_normalization(set, {});
  const data::ChunkDataset ds(set, {}, cfg.dims.horizon_steps, cfg.dims.cond_steps, norm);
  bc::BcOptions opt;
  opt.progress = false;
  const bc::BcResult r = bc::train_bc(cfg, ds, norm, opt);
  PhiloxStream init_rng(cfg.seed, 0);  // train_bc's initialisation stream
  auto init = nn::make_actor<float>(cfg.dims, cfg.network);
  init.init_pytorch(init_rng);
  const auto w0 = init.to_weights();
  EXPECT_EQ(w0.mlp.layers[0].weight.size(), r.model.actor_pretrained.mlp.layers[0].weight.size());
  EXPECT_NE(w0.mlp.layers[0].weight, r.model.actor_pretrained.mlp.layers[0].weight);
}

TEST(Bc, LossGradientMatchesFiniteDifferences) {
  // The SPEC 3 loss and its 2 (pred - eps) / (B Ta Da) gradient, end to end through the
  // actor: replaying the same noise (a copy of the stream) makes the loss a deterministic
  // function of the weights. Float, so central differences with a large step and a loose
  // tolerance; a wrong scale (e.g. a missing factor 2) fails by 50% or more.
  Dimensions d{2, 2, 2, 2, 1};
  auto actor = nn::make_actor<float>(d, {{16, 16, 16}, 8, Activation::kMish, true});
  PhiloxStream init(3);
  actor.init_pytorch(init);
  DdpmConstants q;
  fill_cosine_schedule(20, q);
  const StepCoefficients coef = step_coefficients(q);
  nn::Mat<float> x0 = nn::Mat<float>::Random(4, 32), obs = nn::Mat<float>::Random(2, 32);
  const PhiloxStream noise(11, 2);
  auto params = actor.params();
  nn::zero_grad(params);
  PhiloxStream r = noise;
  bc::bc_loss_step(actor, coef, 20, x0, obs, r, true);
  int checked = 0;
  for (size_t k : {size_t{0}, size_t{3}, params.size() - 2}) {  // time fc1 W, mlp W, output W
    auto& p = params[k];
    const float g = p.grad[1];
    const float v = p.value[1];
    const float h = 1e-2f;
    p.value[1] = v + h;
    r = noise;
    const double lp = bc::bc_loss_step(actor, coef, 20, x0, obs, r, false);
    p.value[1] = v - h;
    r = noise;
    const double lm = bc::bc_loss_step(actor, coef, 20, x0, obs, r, false);
    p.value[1] = v;
    const double num = (lp - lm) / (2 * h);
    EXPECT_NEAR(g, num, 0.05 * std::abs(num) + 1e-4) << p.name;
    checked += std::abs(num) > 1e-3;
  }
  EXPECT_GE(checked, 2);
}

TEST(Bc, SameSeedSameWeights) {
  bc::BcConfig cfg = small_config();
  cfg.n_epochs = 2;
  cfg.network.mlp_dims = {16, 16, 16};
  const data::DemoSet set = deterministic_set(2, 20, 4);
  const Normalization norm = data::compute_normalization(set, {});
  const data::ChunkDataset ds(set, {}, 2, 1, norm);
  bc::BcOptions opt;
  opt.progress = false;
  const auto a = bc::train_bc(cfg, ds, norm, opt), b = bc::train_bc(cfg, ds, norm, opt);
  EXPECT_TRUE(checkpoint::models_equal(a.model, b.model, nullptr));
  cfg.seed = 2;
  const auto c = bc::train_bc(cfg, ds, norm, opt);
  EXPECT_NE(a.model.actor_pretrained.mlp.layers[0].weight, c.model.actor_pretrained.mlp.layers[0].weight);
}

// Trainer forward == runtime forward on the saved checkpoint (issue 3, section 4).
void check_parity(const Dimensions& dims, const nn::NetworkConfig& net, uint64_t seed) {
  nn::DiffusionMlp<float> actor = nn::make_actor<float>(dims, net);
  PhiloxStream rng(seed);
  actor.init_pytorch(rng);
  PolicyModel m;
  m.dims = dims;
  m.normalization.obs_min.assign(dims.obs_dim, -1.0f);
  m.normalization.obs_max.assign(dims.obs_dim, 1.0f);
  m.normalization.action_min.assign(dims.action_dim, -1.0f);
  m.normalization.action_max.assign(dims.action_dim, 1.0f);
  fill_cosine_schedule(20, m.ddpm);
  m.ddpm.ft_denoising_steps = 10;
  m.actor_pretrained = actor.to_weights();
  m.actor_finetuned = m.actor_pretrained;
  m.metadata.creator = "test";
  const std::string path = (tmp_dir() / ("parity_" + std::to_string(seed) + ".dia")).string();
  checkpoint::write_file_atomic(path, m);
  PolicyModel loaded;
  std::string err;
  ASSERT_TRUE(checkpoint::read_file(path, &loaded, &err)) << err;
  const int xd = dims.horizon_steps * dims.action_dim, od = dims.cond_steps * dims.obs_dim;
  nn::DiffusionMlp<float> trainer_net = nn::DiffusionMlp<float>::from_weights(loaded.actor_pretrained, xd, od);
  auto policy = Policy::create(loaded, &err);
  ASSERT_TRUE(policy) << err;
  const int B = 8;
  Session session(*policy, {0, true, B});
  nn::Mat<float> x(xd, B), obs(od, B);
  for (int c = 0; c < B; ++c) {
    for (int i = 0; i < xd; ++i) x(i, c) = rng.normal();
    for (int i = 0; i < od; ++i) obs(i, c) = static_cast<float>(2 * rng.uniform() - 1);
  }
  double worst = 0.0;
  for (int t : {0, 1, 9, 10, 19}) {
    const nn::Mat<float> ours = trainer_net.forward(x, std::vector<int>(B, t), obs);
    nn::Mat<float> theirs(xd, B);
    for (auto id : {ActorId::kPretrained, ActorId::kFinetuned}) {
      ASSERT_EQ(session.predict_noise(id, B, x.data(), t, obs.data(), theirs.data()), Status::kOk);
      worst = std::max(worst, static_cast<double>((ours - theirs).cwiseAbs().maxCoeff()));
    }
  }
  EXPECT_LE(worst, 1e-5);
  std::printf("parity: max |trainer - runtime| = %.3g\n", worst);
}

TEST(Bc, TrainerForwardEqualsRuntimeForward) {
  Dimensions avoid{4, 2, 4, 4, 1}, lift{19, 7, 4, 4, 1}, hist{3, 2, 3, 3, 2};
  check_parity(avoid, {{512, 512, 512}, 16, Activation::kReLU, true}, 1);
  check_parity(lift, {{512, 512, 512}, 16, Activation::kMish, true}, 2);
  check_parity(hist, {{64, 32}, 8, Activation::kMish, false}, 3);
  // DPPO's optional features, as the runtime runs them for imported checkpoints: LayerNorm
  // (plain and residual), the observation encoder, the other activations.
  check_parity(lift, {{64, 64, 64}, 16, Activation::kMish, true, true, {32, 16}}, 4);
  check_parity(avoid, {{64, 48}, 16, Activation::kTanh, false, true}, 5);
  check_parity(hist, {{32, 32, 32}, 8, Activation::kGELU, true, false, {16, 8}}, 6);
  check_parity(avoid, {{32, 32}, 8, Activation::kELU, false}, 7);
  check_parity(avoid, {{32, 32}, 8, Activation::kSoftplus, false}, 8);
}

TEST(Bc, TwoModeDataGivesTwoModePolicy) {
  // Same observation for every sample, actions near +0.8 or -0.8 with equal probability: a
  // mean-regressing policy would answer ~0, a diffusion policy must produce both modes.
  PhiloxStream rng(21, 3);
  data::DemoSet set;
  set.env_name = "two_modes";
  set.action_dim = 1;
  for (int e = 0; e < 4; ++e) {
    data::DemoEpisode ep;
    ep.num_samples = 256;
    ep.obs_width["state"] = 1;
    for (int s = 0; s < ep.num_samples; ++s) {
      ep.obs["state"].push_back(0.5f);
      const float mode = rng.uniform() < 0.5 ? 0.8f : -0.8f;
      ep.actions.push_back(mode + 0.03f * rng.normal());
    }
    set.episodes.push_back(ep);
  }
  bc::BcConfig cfg = small_config();
  cfg.dims = {1, 1, 1, 1, 1};
  cfg.n_epochs = 400;
  cfg.batch_size = 128;
  cfg.first_cycle_steps = 400;
  cfg.learning_rate = 3e-3;
  cfg.min_lr = 1e-4;
  cfg.epoch_start_ema = 20;
  cfg.ema_decay = 0.9;
  const Normalization norm = data::compute_normalization(set, {});
  const data::ChunkDataset ds(set, {}, 1, 1, norm);
  bc::BcOptions opt;
  opt.progress = false;
  const bc::BcResult r = bc::train_bc(cfg, ds, norm, opt);
  std::string err;
  auto policy = Policy::create(r.model, &err);
  ASSERT_TRUE(policy) << err;
  const int N = 1000;
  for (bool deterministic : {true, false}) {
    Session session(*policy, {7, deterministic, N});
    std::vector<float> obs(N, 0.5f), act(N);
    ASSERT_EQ(session.act_batch(N, obs.data(), act.data(), nullptr), Status::kOk);
    int pos = 0, neg = 0, mid = 0;
    for (float a : act) {
      pos += std::abs(a - 0.8f) < 0.2f;
      neg += std::abs(a + 0.8f) < 0.2f;
      mid += std::abs(a) < 0.3f;
    }
    std::printf("two modes (deterministic=%d): near +0.8 %d, near -0.8 %d, near 0 %d of %d\n", deterministic, pos,
                neg, mid, N);
    EXPECT_GE(pos, 0.3 * N);
    EXPECT_LE(pos, 0.7 * N);
    EXPECT_GE(neg, 0.3 * N);
    EXPECT_LE(neg, 0.7 * N);
    EXPECT_LT(mid, 0.1 * N);
  }
}

TEST(Bc, PretrainPathWritesCheckpointAndMetrics) {
  const auto dir = tmp_dir() / "run";
  const std::string h5 = (tmp_dir() / "demos.hdf5").string();
  data::write_robomimic_hdf5(h5, deterministic_set(3, 30, 5));
  const std::string yaml = R"(
env: synthetic
obs_dim: 2
action_dim: 1
horizon_steps: 2
act_steps: 2
cond_steps: 1
denoising_steps: 10
seed: 5
train_dataset_path: )" + h5 + R"(
logdir: )" + dir.string() + R"(
train:
  n_epochs: 3
  batch_size: 16
  learning_rate: 1e-3
  weight_decay: 1e-6
  lr_scheduler: {first_cycle_steps: 3, warmup_steps: 1, min_lr: 1e-4}
  epoch_start_ema: 1
  update_ema_freq: 1
  save_model_freq: 2
model:
  network: {mlp_dims: [16, 16, 16], time_dim: 8, residual_style: true, activation_type: Mish}
ema: {decay: 0.9}
)";
  config::Config cfg = config::Config::from_string(yaml, {"train.n_epochs=4"});
  const bc::BcConfig c = bc::load_bc_config(cfg);
  EXPECT_EQ(c.n_epochs, 4);
  std::string out;
  const bc::BcResult r = bc::run_pretrain(c, cfg.dump(), &out, false);
  PolicyModel loaded;
  std::string err;
  ASSERT_TRUE(checkpoint::read_file(out, &loaded, &err)) << err;
  EXPECT_TRUE(checkpoint::models_equal(loaded, [&] { PolicyModel m = r.model; m.schema_version = loaded.schema_version; return m; }(), &err)) << err;
  EXPECT_NE(loaded.metadata.config_text.find("n_epochs: 4"), std::string::npos);
  EXPECT_EQ(loaded.metadata.creator.rfind("dia ", 0), 0u);
  EXPECT_EQ(loaded.ddpm.denoising_steps, 10);
  EXPECT_TRUE(std::filesystem::exists(dir / "checkpoint" / "state_2.dia"));
  std::ifstream csv(dir / "metrics.csv");
  std::string line;
  int lines = 0;
  while (std::getline(csv, line)) ++lines;
  EXPECT_EQ(lines, 1 + 4);  // header + one row per epoch
  // A wrong obs_dim against the data is an error naming both widths.
  config::Config bad = config::Config::from_string(yaml, {"obs_dim=3"});
  const bc::BcConfig cb = bc::load_bc_config(bad);
  try {
    bc::run_pretrain(cb, "", nullptr, false);
    ADD_FAILURE() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("obs_dim is 3"), std::string::npos) << e.what();
  }
}

TEST(Bc, ConfigErrorsNameTheKey) {
  const std::string base = "obs_dim: 4\naction_dim: 2\nhorizon_steps: 4\ndenoising_steps: 20\n"
                           "train_dataset_path: x.hdf5\ntrain: {n_epochs: 1, batch_size: 4, learning_rate: 1e-4}\n";
  auto err = [&](const std::vector<std::string>& ov) {
    try {
      config::Config c = config::Config::from_string(base, ov);
      bc::load_bc_config(c);
    } catch (const config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(err({}), "");
  EXPECT_NE(err({"train.n_epoch=3"}).find("train.n_epoch'"), std::string::npos);
  EXPECT_NE(err({"model.network.activation_type=Swish"}).find("activation_type"), std::string::npos);
  EXPECT_NE(err({"train.batch_size=0"}).find("train.batch_size"), std::string::npos);
  EXPECT_NE(err({"model.network.mlp_dims=[64,64]", "model.network.residual_style=true"}).find("mlp_dims"),
            std::string::npos);
  EXPECT_NE(err({"model.horizon_steps=8"}).find("disagrees"), std::string::npos);
  EXPECT_NE(err({"train.lr_scheduler.warmup_steps=5"}).find("warmup_steps"), std::string::npos);
}

TEST(Bc, ShippedConfigsLoad) {
  for (const char* task : {"avoid_m1", "avoid_m2", "avoid_m3", "lift"}) {
    const std::string path = std::string(DIA_SOURCE_DIR) + "/configs/" + task + "/pretrain.yaml";
    config::Config c = config::Config::from_file(path);
    bc::BcConfig b;
    ASSERT_NO_THROW(b = bc::load_bc_config(c)) << path;
    EXPECT_EQ(b.network.mlp_dims, (std::vector<int>{512, 512, 512})) << task;
    EXPECT_EQ(b.network.time_dim, 16);
    EXPECT_EQ(b.denoising_steps, 20);
    EXPECT_EQ(b.dims.horizon_steps, 4);
    EXPECT_EQ(b.network.activation_type, std::string(task) == "lift" ? Activation::kMish : Activation::kReLU);
  }
}

}  // namespace
}  // namespace dia::test
