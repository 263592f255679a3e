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

// A key=value override is blamed on the command line, not on the file (for `dia demo` a
// temporary file the program wrote), and an unknown key gets the nearest known key.
TEST(Config, OverrideErrorsNameTheCommandLine) {
  Config c = Config::from_string("train:\n  n_train_itr: 3\n", {"train.n_train_itrr=3"}, "ft.yaml");
  c.get_int("train.n_train_itr");
  std::string e = error_of([&] { c.check_all_used(); });
  EXPECT_NE(e.find("command line"), std::string::npos) << e;
  EXPECT_NE(e.find("'train.n_train_itrr=3'"), std::string::npos) << e;
  EXPECT_NE(e.find("did you mean 'train.n_train_itr'?"), std::string::npos) << e;
  EXPECT_EQ(e.find("ft.yaml"), std::string::npos) << e;
  // A bad value typed on the command line, for a key the file has too.
  Config d = Config::from_string("seed: 1\n", {"seed=abc"}, "ft.yaml");
  e = error_of([&] { d.get_int("seed"); });
  EXPECT_NE(e.find("command line"), std::string::npos) << e;
  EXPECT_NE(e.find("'seed=abc'"), std::string::npos) << e;
  EXPECT_EQ(e.find("ft.yaml"), std::string::npos) << e;
  // A mapping given on the command line: its keys are the command line's.
  Config m = Config::from_string("seed: 1\n", {"dia={alpha: 1}"}, "ft.yaml");
  m.get_int("seed");
  m.get_double("dia.alfa", 0.5);
  e = error_of([&] { m.check_all_used(); });
  EXPECT_NE(e.find("command line: unknown key 'dia.alpha' in override 'dia={alpha: 1}' (did you mean 'dia.alfa'?)"),
            std::string::npos) << e;
  // The file's own unknown key still names the file, with its suggestion; each source
  // gets its own list.
  Config f = Config::from_string("train:\n  n_train_itr: 3\n  n_train_itrr: 4\n", {"sed=2"}, "ft.yaml");
  f.get_int("train.n_train_itr");
  f.get_int("seed", 0);
  e = error_of([&] { f.check_all_used(); });
  EXPECT_NE(e.find("ft.yaml: unknown key 'train.n_train_itrr' (did you mean 'train.n_train_itr'?)"), std::string::npos)
      << e;
  EXPECT_NE(e.find("command line: unknown key 'sed' in override 'sed=2' (did you mean 'seed'?)"), std::string::npos)
      << e;
  // Nothing close: no suggestion.
  Config g = Config::from_string("seed: 1\nfrobnicate: 2\n", {}, "ft.yaml");
  g.get_int("seed");
  e = error_of([&] { g.check_all_used(); });
  EXPECT_NE(e.find("'frobnicate'"), std::string::npos) << e;
  EXPECT_EQ(e.find("did you mean"), std::string::npos) << e;
}

// A required key that is missing because it was misspelt: the error names the misspelt key
// and where it was given (the file, or an override on the command line).
TEST(Config, MissingRequiredKeyNamesTheMisspeltOne) {
  Config f = Config::from_string("train:\n  n_train_itrr: 3\n", {}, "ft.yaml");
  std::string e = error_of([&] { f.get_int("train.n_train_itr"); });
  EXPECT_NE(e.find("ft.yaml: key 'train.n_train_itr': missing (required)"), std::string::npos) << e;
  EXPECT_NE(e.find("ft.yaml gives 'train.n_train_itrr'"), std::string::npos) << e;
  Config o = Config::from_string("seed: 1\n", {"train.n_train_itrr=3"}, "ft.yaml");
  e = error_of([&] { o.get_int("train.n_train_itr"); });
  EXPECT_NE(e.find("the command line gives 'train.n_train_itrr' in override 'train.n_train_itrr=3'"),
            std::string::npos) << e;
  // Nothing close among the keys given: the plain message.
  Config n = Config::from_string("seed: 1\n", {}, "ft.yaml");
  e = error_of([&] { n.get_int("train.n_train_itr"); });
  EXPECT_NE(e.find("missing (required)"), std::string::npos) << e;
  EXPECT_EQ(e.find("did you mean"), std::string::npos) << e;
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

// issue 12: yaml-cpp accepts a repeated key (one silently wins); the loader refuses it.
TEST(Config, DuplicateKeysAreRefused) {
  const std::string e = error_of([] {
    Config::from_string("seed: 1\ntrain:\n  gamma: 0.99\n  n_epochs: 3\n  gamma: 0.5\n", {}, "dup.yaml");
  });
  EXPECT_NE(e.find("duplicate key 'train.gamma'"), std::string::npos) << e;
  EXPECT_NE(e.find("lines 3 and 5"), std::string::npos) << e;
  EXPECT_NE(e.find("dup.yaml"), std::string::npos) << e;
  EXPECT_NE(error_of([] { Config::from_string("seed: 1\nseed: 1\n"); }).find("duplicate key 'seed'"),
            std::string::npos);
  // Inside a list of mappings too; the same key in different mappings is fine.
  EXPECT_NE(error_of([] { Config::from_string("a:\n  - {x: 1, x: 2}\n"); }).find("duplicate key 'a[0].x'"),
            std::string::npos);
  EXPECT_NO_THROW(Config::from_string("a: {x: 1}\nb: {x: 1}\n"));
  // An override replaces a key (that is its purpose), never duplicates it.
  Config c = Config::from_string("seed: 1\n", {"seed=2"});
  EXPECT_EQ(c.get_int("seed"), 2);
  EXPECT_NO_THROW(Config::from_string(c.dump()));
}

// Found by bench/fuzz (config harness): bytes that are not UTF-8 did not survive dump()
// and load, so a run's config.yaml could name a different key or path than the run used.
TEST(Config, InvalidUtf8IsRefused) {
  EXPECT_NE(error_of([] { Config::from_string("a\xff: 1\n", {}, "bad.yaml"); }).find("not valid UTF-8 at byte 1"),
            std::string::npos);
  EXPECT_NE(error_of([] { Config::from_string("a: 1\n", {"a=\xc3"}); }).find("not valid UTF-8"), std::string::npos);
  EXPECT_NE(error_of([] { Config::from_string("a: \xc0\xaf\n"); }).find("not valid UTF-8"), std::string::npos);
  // Control characters, raw or from escapes (bench/fuzz: NULs in override keys).
  EXPECT_NE(error_of([] { Config::from_string(std::string("a\0b: 1\n", 7)); }).find("control character 0x00"),
            std::string::npos);
  EXPECT_NE(error_of([] { Config::from_string("a: \"x\\x01y\"\n"); }).find("control character 0x01"),
            std::string::npos);
  EXPECT_NE(error_of([] { Config::from_string("a: 1\n", {std::string("b\0c=1", 5)}); }).find("control character"),
            std::string::npos);
  EXPECT_NO_THROW(Config::from_string("a: \"tab\\there\"\nb: 1\r\n"));
  Config ok = Config::from_string("name: \xc3\xa9t\xc3\xa9 \xe2\x9c\x93\n");  // "été ✓"
  EXPECT_EQ(Config::from_string(ok.dump()).get_string("name"), "\xc3\xa9t\xc3\xa9 \xe2\x9c\x93");
}

// issue 12: the dump is the effective configuration, every applied default included, so a
// run's config.yaml states every value it used.
TEST(Config, DumpRecordsEveryAppliedDefault) {
  Config c = Config::from_string("train:\n  n_epochs: 3\n");
  c.get_int("train.n_epochs", 99);
  EXPECT_EQ(c.get_int("train.batch_size", 16), 16);
  EXPECT_DOUBLE_EQ(c.get_double("model.lr", 0.25), 0.25);
  EXPECT_EQ(c.get_string("name", std::string("run")), "run");
  EXPECT_FALSE(c.get_bool("model.residual", false));
  EXPECT_EQ(c.get_int_list("model.dims", std::vector<int64_t>{8, 8}), (std::vector<int64_t>{8, 8}));
  EXPECT_FALSE(c.get_optional_double("model.clip").has_value());
  EXPECT_NO_THROW(c.check_all_used());
  Config back = Config::from_string(c.dump());
  EXPECT_EQ(back.get_int("train.n_epochs"), 3);  // given: kept
  EXPECT_EQ(back.get_int("train.batch_size"), 16);  // defaults: now explicit (no default given)
  EXPECT_DOUBLE_EQ(back.get_double("model.lr"), 0.25);
  EXPECT_EQ(back.get_string("name"), "run");
  EXPECT_FALSE(back.get_bool("model.residual"));
  EXPECT_EQ(back.get_int_list("model.dims"), (std::vector<int64_t>{8, 8}));
  EXPECT_NE(c.dump().find("clip: ~"), std::string::npos) << c.dump();
  // A required key stays an error and is not invented.
  EXPECT_NE(error_of([&] { c.get_int("train.n_train_itr"); }).find("missing (required)"), std::string::npos);
  EXPECT_EQ(c.dump().find("n_train_itr"), std::string::npos);
}

}  // namespace
}  // namespace dia::test
