// Config loading: typed reads, defaults, ranges, overrides, unknown keys.
#include <gtest/gtest.h>

#include "trainer/config/config.h"

namespace dia::test {
namespace {

using config::Config;
using config::ConfigError;
using config::Range;

const char* kYaml = R"(
seed: 3
train:
  n_epochs: 10
  learning_rate: 1e-4
  lr_scheduler:
    warmup_steps: 2
model:
  network:
    mlp_dims: [512, 512, 512]
    activation_type: ReLU
    residual_style: true
wandb:
  entity: x
)";

template <class F>
std::string error_of(F f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Config, TypedReadsAndDefaults) {
  Config c = Config::from_string(kYaml);
  EXPECT_EQ(c.get_int("seed"), 3);
  EXPECT_EQ(c.get_int("train.n_epochs"), 10);
  EXPECT_DOUBLE_EQ(c.get_double("train.learning_rate"), 1e-4);
  EXPECT_EQ(c.get_int("train.lr_scheduler.warmup_steps"), 2);
  EXPECT_EQ(c.get_int_list("model.network.mlp_dims"), (std::vector<int64_t>{512, 512, 512}));
  EXPECT_EQ(c.get_string("model.network.activation_type", std::nullopt, {"Mish", "ReLU"}), "ReLU");
  EXPECT_TRUE(c.get_bool("model.network.residual_style"));
  EXPECT_EQ(c.get_int("train.batch_size", 16), 16);  // default
  c.ignore("wandb");
  EXPECT_NO_THROW(c.check_all_used());
}

TEST(Config, UnknownKeyIsNamed) {
  Config c = Config::from_string("train:\n  n_epochs: 3\n  n_epoch: 4\n", {}, "cfg.yaml");
  c.get_int("train.n_epochs");
  const std::string e = error_of([&] { c.check_all_used(); });
  EXPECT_NE(e.find("train.n_epoch'"), std::string::npos) << e;
  EXPECT_NE(e.find("cfg.yaml"), std::string::npos) << e;
}

TEST(Config, BadValuesAreNamed) {
  Config c = Config::from_string("a: abc\nb: 3.5\nc: -1\nd: [1, x]\ne: Tanh\nf: maybe\n");
  std::string e = error_of([&] { c.get_double("a"); });
  EXPECT_NE(e.find("'a'"), std::string::npos) << e;
  e = error_of([&] { c.get_int("b"); });
  EXPECT_NE(e.find("'b'"), std::string::npos) << e;
  EXPECT_NE(e.find("3.5"), std::string::npos) << e;
  e = error_of([&] { c.get_int("c", std::nullopt, Range::at_least(1)); });
  EXPECT_NE(e.find("out of range"), std::string::npos) << e;
  e = error_of([&] { c.get_int_list("d"); });
  EXPECT_NE(e.find("element 1"), std::string::npos) << e;
  e = error_of([&] { c.get_string("e", std::nullopt, {"Mish", "ReLU"}); });
  EXPECT_NE(e.find("Tanh"), std::string::npos) << e;
  e = error_of([&] { c.get_bool("f"); });
  EXPECT_NE(e.find("'f'"), std::string::npos) << e;
  e = error_of([&] { c.get_int("missing.key"); });
  EXPECT_NE(e.find("missing.key"), std::string::npos) << e;
}

TEST(Config, OverridesParseAsYaml) {
  Config c = Config::from_string(kYaml, {"train.n_epochs=50", "model.network.mlp_dims=[64, 64, 64]",
                                         "train.lr_scheduler.min_lr=1e-5", "new.key=7"});
  EXPECT_EQ(c.get_int("train.n_epochs"), 50);
  EXPECT_EQ(c.get_int_list("model.network.mlp_dims"), (std::vector<int64_t>{64, 64, 64}));
  EXPECT_DOUBLE_EQ(c.get_double("train.lr_scheduler.min_lr"), 1e-5);
  // An override of a key nothing reads is an unknown key like any other.
  c.get_int("seed");
  c.get_double("train.learning_rate");
  c.get_int("train.lr_scheduler.warmup_steps");
  c.get_string("model.network.activation_type");
  c.get_bool("model.network.residual_style");
  c.ignore("wandb");
  const std::string e = error_of([&] { c.check_all_used(); });
  EXPECT_NE(e.find("new.key"), std::string::npos) << e;
  EXPECT_NE(c.dump().find("n_epochs: 50"), std::string::npos) << c.dump();
}

TEST(Config, MalformedOverrides) {
  EXPECT_NE(error_of([] { Config::from_string(kYaml, {"train.n_epochs"}); }).find("key.sub=value"), std::string::npos);
  EXPECT_NE(error_of([] { Config::from_string(kYaml, {"seed.x=1"}); }).find("'seed' is a value"), std::string::npos);
  EXPECT_NE(error_of([] { Config::from_string(kYaml, {"train=1"}); }).find("mapping"), std::string::npos);
  EXPECT_NE(error_of([] { Config::from_string(kYaml, {"a..b=1"}); }).find("empty"), std::string::npos);
  EXPECT_NE(error_of([] { Config::from_string("a: [1,\n"); }).find("YAML"), std::string::npos);
  EXPECT_NE(error_of([] { Config::from_file("/nonexistent/x.yaml"); }).find("/nonexistent/x.yaml"),
            std::string::npos);
}

}  // namespace
}  // namespace dia::test
