// Round trip and format facts of .dia checkpoints (issue 2, sections 2 and 6).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <stdexcept>
#include <string>

#include "dia.h"  // DIA_VERSION_*
#include "dia_checkpoint_generated.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "test_checkpoint_common.h"

namespace dia::checkpoint {
namespace {

namespace fs = std::filesystem;
namespace fb = ::dia_fb;
using testing::AlignedBytes;
using testing::small_full_model;
using testing::small_full_spec;

// A fresh directory per test, removed afterwards.
class TempDir {
 public:
  TempDir() {
    std::string templ = (fs::temp_directory_path() / "dia_ck_XXXXXX").string();
    if (!::mkdtemp(templ.data())) throw std::runtime_error("mkdtemp failed");
    path_ = templ;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }
  size_t entries() const {
    return static_cast<size_t>(
        std::distance(fs::directory_iterator(path_), fs::directory_iterator()));
  }

 private:
  fs::path path_;
};

std::vector<uint8_t> read_bytes(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(f)),
                              std::istreambuf_iterator<char>());
}

// Makes the finetuned actor and the Q targets differ from their sources and sets every
// scalar to a non-default value, so a reader that mixed them up or dropped a field fails.
PolicyModel distinctive_model() {
  PolicyModel m = small_full_model(7);
  m.actor_finetuned.mlp.layers[1].weight[3] += 0.25f;
  m.actor_finetuned.time_fc2.bias[0] = -0.0f;  // sign of zero must survive
  m.actor_pretrained.mlp.layers[0].bias[1] = std::numeric_limits<float>::denorm_min();
  m.critics->q_target_heads[1].layers[0].weight[2] -= 0.5f;
  m.ddpm.denoised_clip_value = 0.75f;
  m.ddpm.randn_clip_value = 2.5f;
  m.ddpm.final_action_clip_value = 0.9f;
  m.ddpm.min_sampling_denoising_std = 0.05f;
  m.ddpm.min_logprob_denoising_std = 0.2f;
  m.normalization.obs_min = {-3.0f, 0.0f, 1.0f};
  m.normalization.obs_max = {3.0f, 0.0f, 2.5f};  // a zero range is allowed (maps to 0)
  m.normalization.action_min = {-0.5f, -2.0f};
  m.normalization.action_max = {0.5f, 2.0f};
  m.metadata.task_name = "avoid \xc3\xa9";
  m.metadata.config_text = std::string("a: 1\n\0b: 2\n", 11);  // embedded NUL kept
  m.metadata.creator = "dia test";
  return m;
}

PolicyModel parse_or_die(const std::vector<uint8_t>& bytes) {
  PolicyModel out;
  std::string error;
  EXPECT_TRUE(parse(bytes.data(), bytes.size(), &out, &error)) << error;
  return out;
}

TEST(CheckpointRoundTrip, PreservesEveryFieldWithCritics) {
  PolicyModel m = distinctive_model();
  m.schema_version = required_schema_version(m);  // what the reader reports (1: no schema-2 feature)
  const PolicyModel back = parse_or_die(serialize(m));
  std::string where;
  EXPECT_TRUE(models_equal(m, back, &where)) << "first difference: " << where;
  EXPECT_EQ(back.schema_version, 1u);  // the writer stores the oldest version that holds it
  ASSERT_TRUE(back.critics);
  EXPECT_TRUE(back.critics->value);
  EXPECT_EQ(back.critics->q_heads.size(), 2u);
  EXPECT_EQ(back.critics->q_target_heads.size(), 2u);
  ASSERT_TRUE(back.critics->inner_value);
  ASSERT_TRUE(back.ddpm.final_action_clip_value);
  EXPECT_EQ(*back.ddpm.final_action_clip_value, 0.9f);
  EXPECT_TRUE(std::signbit(back.actor_finetuned.time_fc2.bias[0]));
}

TEST(CheckpointRoundTrip, PreservesEveryFieldWithoutCriticsOrFinalClip) {
  RandomModelSpec s;
  s.obs_dim = 5, s.action_dim = 3, s.horizon_steps = 4, s.act_steps = 2, s.cond_steps = 3;
  s.denoising_steps = 7, s.ft_denoising_steps = 0;
  s.mlp_dims = {12, 9};
  s.residual_style = false;
  s.activation = Activation::kReLU;
  s.time_dim = 6;
  s.obs_min = -4.0f, s.obs_max = 4.0f, s.action_min = -0.25f, s.action_max = 0.75f;
  PolicyModel m = make_random_model(s, 42);
  m.schema_version = required_schema_version(m);
  ASSERT_FALSE(m.critics);
  ASSERT_FALSE(m.ddpm.final_action_clip_value);
  const PolicyModel back = parse_or_die(serialize(m));
  std::string where;
  EXPECT_TRUE(models_equal(m, back, &where)) << where;
  EXPECT_FALSE(back.critics);
  EXPECT_FALSE(back.ddpm.final_action_clip_value);
  EXPECT_FALSE(back.actor_pretrained.mlp.residual_style);
  EXPECT_EQ(back.actor_pretrained.mlp.activation, Activation::kReLU);
}

TEST(CheckpointRoundTrip, PreservesEmptyCriticsAndHeadsWithoutTargets) {
  PolicyModel m = small_full_model(3);
  m.schema_version = required_schema_version(m);
  m.critics->value.reset();
  m.critics->inner_value.reset();
  m.critics->q_target_heads.clear();
  PolicyModel back = parse_or_die(serialize(m));
  std::string where;
  EXPECT_TRUE(models_equal(m, back, &where)) << where;

  m.critics = CriticWeights{};  // present but empty: still "present" after the trip
  back = parse_or_die(serialize(m));
  EXPECT_TRUE(models_equal(m, back, &where)) << where;
  EXPECT_TRUE(back.critics.has_value());
}

TEST(CheckpointRoundTrip, DefaultValuedScalarsReadBack) {
  // FlatBuffers omits a scalar equal to its schema default; the reader must still give it.
  RandomModelSpec s = small_full_spec();
  s.cond_steps = 1;
  s.final_action_clip_value.reset();
  PolicyModel m = make_random_model(s, 4);
  m.ddpm.denoised_clip_value = 1.0f;
  m.ddpm.randn_clip_value = 3.0f;
  m.ddpm.min_sampling_denoising_std = 0.1f;
  m.ddpm.min_logprob_denoising_std = 0.1f;
  m.schema_version = required_schema_version(m);
  const PolicyModel back = parse_or_die(serialize(m));
  std::string where;
  EXPECT_TRUE(models_equal(m, back, &where)) << where;
  EXPECT_EQ(back.dims.cond_steps, 1);
}

TEST(CheckpointRoundTrip, ThroughAtomicFile) {
  TempDir dir;
  const fs::path path = dir.path() / "policy.dia";
  PolicyModel m = distinctive_model();
  m.schema_version = required_schema_version(m);
  write_file_atomic(path.string(), m);
  EXPECT_EQ(dir.entries(), 1u) << "the temporary file must be gone";
  PolicyModel back;
  std::string error;
  ASSERT_TRUE(read_file(path.string(), &back, &error)) << error;
  std::string where;
  EXPECT_TRUE(models_equal(m, back, &where)) << where;
  // The file is exactly serialize()'s bytes.
  EXPECT_EQ(read_bytes(path), serialize(m));

  // Overwriting replaces the content.
  PolicyModel m2 = small_full_model(99);
  m2.schema_version = required_schema_version(m2);
  write_file_atomic(path.string(), m2);
  ASSERT_TRUE(read_file(path.string(), &back, &error)) << error;
  EXPECT_TRUE(models_equal(m2, back, &where)) << where;
  EXPECT_EQ(dir.entries(), 1u);
}

TEST(CheckpointFormat, IdentifierAtBytes4To7AndVersionField) {
  const std::vector<uint8_t> b = serialize(small_full_model());
  ASSERT_GE(b.size(), 8u);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(b.data() + 4), 4), "DIA1");
  EXPECT_STREQ(kFileIdentifier, "DIA1");
  EXPECT_STREQ(fb::CheckpointIdentifier(), "DIA1");
  EXPECT_STREQ(fb::CheckpointExtension(), "dia");
  AlignedBytes a(b);
  // The writer stores the oldest version that holds the model: 1 without schema-2 features.
  EXPECT_EQ(fb::GetCheckpoint(a.data())->schema_version(), required_schema_version(small_full_model()));
  EXPECT_EQ(required_schema_version(small_full_model()), 1u);
}

TEST(CheckpointFormat, FloatVectorsAre32ByteAlignedInTheBuffer) {
  const std::vector<uint8_t> b = serialize(small_full_model());
  AlignedBytes a(b);
  const uint8_t* base = a.data();
  const fb::Checkpoint* c = fb::GetCheckpoint(base);
  auto offset = [&](const flatbuffers::Vector<float>* v) {
    return static_cast<size_t>(reinterpret_cast<const uint8_t*>(v->data()) - base);
  };
  std::vector<const flatbuffers::Vector<float>*> vs = {
      c->normalization()->obs_min(),
      c->normalization()->action_max(),
      c->ddpm()->betas(),
      c->ddpm()->alphas_cumprod_prev(),
      c->actor_pretrained()->time_fc1()->weight(),
      c->actor_finetuned()->time_fc2()->bias(),
      c->critics()->value()->layers()->Get(0)->weight()};
  for (const fb::Linear* l : *c->actor_pretrained()->mlp()->layers()) {
    vs.push_back(l->weight());
    vs.push_back(l->bias());
  }
  for (const auto* v : vs) {
    ASSERT_NE(v, nullptr);
    EXPECT_EQ(offset(v) % 32, 0u) << "vector at offset " << offset(v);
  }
  // The buffer length is a multiple of 32 too (FlatBuffers aligns the whole buffer to its
  // largest alignment), so a file mapped at a page boundary keeps these alignments.
  EXPECT_EQ(b.size() % 32, 0u);
}

TEST(CheckpointFormat, WeightsAreRowMajorOutByIn) {
  // The schema's documented layout: element (o, i) of a Linear is weight[o * in + i].
  PolicyModel m = small_full_model();
  LinearWeights& l = m.actor_pretrained.mlp.layers[0];
  const int o = 2, i = 5;
  l.weight[static_cast<size_t>(o * l.in + i)] = 123.5f;
  AlignedBytes a(serialize(m));
  const fb::Linear* fl = fb::GetCheckpoint(a.data())->actor_pretrained()->mlp()->layers()->Get(0);
  EXPECT_EQ(fl->in_features(), l.in);
  EXPECT_EQ(fl->out_features(), l.out);
  EXPECT_EQ(fl->weight()->Get(static_cast<flatbuffers::uoffset_t>(o * l.in + i)), 123.5f);
}

TEST(CheckpointFormat, Crc32MatchesTheStandardCheckValue) {
  const char* s = "123456789";
  EXPECT_EQ(detail::crc32(s, 9), 0xCBF43926u);  // CRC-32/ISO-HDLC check value (zlib)
  EXPECT_EQ(detail::crc32(s + 4, 5, detail::crc32(s, 4)), 0xCBF43926u);
  EXPECT_EQ(detail::crc32(nullptr, 0), 0u);
}

TEST(CheckpointFormat, MisalignedInputIsParsed) {
  const std::vector<uint8_t> b = serialize(small_full_model());
  std::vector<uint8_t> shifted(b.size() + 1);
  std::memcpy(shifted.data() + 1, b.data(), b.size());
  PolicyModel out;
  std::string error;
  EXPECT_TRUE(parse(shifted.data() + 1, b.size(), &out, &error)) << error;
  EXPECT_TRUE(models_equal(parse_or_die(b), out));
}

TEST(CheckpointFormat, NewerSchemaVersionIsUnsupported) {
  AlignedBytes a(serialize(small_full_model()));
  auto* root = flatbuffers::GetMutableRoot<flatbuffers::Table>(a.data());
  ASSERT_TRUE(root->SetField<uint32_t>(fb::Checkpoint::VT_SCHEMA_VERSION, kSchemaVersion + 1, 0));
  ASSERT_TRUE(detail::reseal(a.data(), a.size));
  PolicyModel out;
  std::string error;
  EXPECT_EQ(parse_with_status(a.data(), a.size, &out, &error), LoadStatus::kUnsupported);
  EXPECT_NE(error.find("schema_version"), std::string::npos) << error;

  ASSERT_TRUE(root->SetField<uint32_t>(fb::Checkpoint::VT_SCHEMA_VERSION, 0, 0));
  ASSERT_TRUE(detail::reseal(a.data(), a.size));
  EXPECT_EQ(parse_with_status(a.data(), a.size, &out, &error), LoadStatus::kBadCheckpoint);
  EXPECT_NE(error.find("schema_version"), std::string::npos) << error;
}

TEST(CheckpointFormat, UnknownActivationIsUnsupported) {
  PolicyModel m = small_full_model();
  m.actor_pretrained.mlp.activation = static_cast<Activation>(7);
  const std::vector<uint8_t> b = detail::serialize_unchecked(m);
  PolicyModel out;
  std::string error;
  EXPECT_EQ(parse_with_status(b.data(), b.size(), &out, &error), LoadStatus::kUnsupported);
  EXPECT_NE(error.find("actor_pretrained.mlp.activation"), std::string::npos) << error;
}

TEST(CheckpointEquality, NamesTheFirstDifference) {
  const PolicyModel a = small_full_model();
  PolicyModel b = a;
  std::string where;
  EXPECT_TRUE(models_equal(a, b, &where));
  b.critics->q_target_heads[1].layers[0].weight[3] += 1.0f;
  EXPECT_FALSE(models_equal(a, b, &where));
  EXPECT_EQ(where, "critics.q_target_heads[1].layers[0].weight[3]");
  b = a;
  b.ddpm.final_action_clip_value.reset();
  EXPECT_FALSE(models_equal(a, b, &where));
  EXPECT_EQ(where, "ddpm.final_action_clip_value (presence)");
  b = a;
  b.metadata.creator += "x";
  EXPECT_FALSE(models_equal(a, b, &where));
  EXPECT_EQ(where, "metadata.creator");
  b = a;
  b.schema_version = a.schema_version + 1;
  EXPECT_FALSE(models_equal(a, b, &where));
  b = a;
  b.actor_finetuned.mlp.layers[0].bias[0] = -b.actor_finetuned.mlp.layers[0].bias[0];
  EXPECT_FALSE(models_equal(a, b, &where));
  EXPECT_EQ(where, "actor_finetuned.mlp.layers[0].bias[0]");
}

TEST(CheckpointWrite, SerializeRefusesAnInvalidModel) {
  PolicyModel m = small_full_model();
  m.actor_finetuned.mlp.layers[2].weight.resize(10);
  try {
    serialize(m);
    FAIL() << "serialize accepted an invalid model";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "actor_finetuned.mlp.layers[2].weight: expected 64 floats, got 10"),
              std::string::npos)
        << e.what();
  }
}

TEST(CheckpointWrite, MissingDirectoryThrowsNamingThePath) {
  TempDir dir;
  const std::string path = (dir.path() / "no_such_dir" / "p.dia").string();
  try {
    write_file_atomic(path, small_full_model());
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(path));
  EXPECT_EQ(dir.entries(), 0u);
}

TEST(CheckpointWrite, ParentIsAFileThrows) {
  TempDir dir;
  const fs::path file = dir.path() / "plain";
  std::ofstream(file) << "x";
  EXPECT_THROW(write_file_atomic((file / "p.dia").string(), small_full_model()),
               std::runtime_error);
  EXPECT_EQ(dir.entries(), 1u);
}

TEST(CheckpointWrite, FailedWriteLeavesTheExistingFileIntact) {
  TempDir dir;
  const fs::path path = dir.path() / "policy.dia";
  const PolicyModel old_model = small_full_model(5);
  write_file_atomic(path.string(), old_model);
  const std::vector<uint8_t> old_bytes = read_bytes(path);

  // A file-size limit below the checkpoint's size makes write() fail with EFBIG, which
  // works even as root (a read-only directory does not stop root).
  PolicyModel big = make_random_model(small_full_spec(), 6);
  const size_t new_size = serialize(big).size();
  ASSERT_GT(new_size, 1024u);
  struct sigaction ignore {
  }, previous{};
  ignore.sa_handler = SIG_IGN;
  ASSERT_EQ(::sigaction(SIGXFSZ, &ignore, &previous), 0);
  rlimit old_limit{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old_limit), 0);
  rlimit small_limit = old_limit;
  small_limit.rlim_cur = 512;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small_limit), 0);
  bool threw = false;
  std::string what;
  try {
    write_file_atomic(path.string(), big);
  } catch (const std::runtime_error& e) {
    threw = true;
    what = e.what();
  }
  ::setrlimit(RLIMIT_FSIZE, &old_limit);
  ::sigaction(SIGXFSZ, &previous, nullptr);
  EXPECT_TRUE(threw);
  EXPECT_NE(what.find(path.string()), std::string::npos) << what;
  EXPECT_EQ(read_bytes(path), old_bytes) << "the old checkpoint must be untouched";
  EXPECT_EQ(dir.entries(), 1u) << "the temporary file must be removed";

  // An invalid model never touches the file either.
  PolicyModel bad = old_model;
  bad.ddpm.ft_denoising_steps = 100;
  EXPECT_THROW(write_file_atomic(path.string(), bad), std::invalid_argument);
  EXPECT_EQ(read_bytes(path), old_bytes);
}

TEST(CheckpointRead, MissingFileAndDirectoryGiveIoErrors) {
  TempDir dir;
  PolicyModel out;
  std::string error;
  const std::string missing = (dir.path() / "absent.dia").string();
  EXPECT_EQ(read_file_with_status(missing, &out, &error), LoadStatus::kIoError);
  EXPECT_NE(error.find(missing), std::string::npos) << error;
  error.clear();
  EXPECT_FALSE(read_file(dir.path().string(), &out, &error));
  EXPECT_FALSE(error.empty());
  // An empty file is a bad checkpoint, named by its path.
  const fs::path empty = dir.path() / "empty.dia";
  std::ofstream(empty).close();
  EXPECT_EQ(read_file_with_status(empty.string(), &out, &error), LoadStatus::kBadCheckpoint);
  EXPECT_NE(error.find(empty.string()), std::string::npos) << error;
}

TEST(RandomModel, IsDeterministicValidAndPyTorchInitialised) {
  const RandomModelSpec s = small_full_spec();
  const PolicyModel a = make_random_model(s, 11), b = make_random_model(s, 11),
                    c = make_random_model(s, 12);
  EXPECT_TRUE(models_equal(a, b));
  EXPECT_FALSE(models_equal(a, c));
  std::string error;
  EXPECT_TRUE(validate(a, &error)) << error;
  // Fine-tuned actor and Q targets start as exact copies.
  std::string where;
  PolicyModel tmp = a;
  tmp.actor_pretrained = a.actor_finetuned;
  EXPECT_TRUE(models_equal(a, tmp, &where)) << where;
  for (size_t i = 0; i < a.critics->q_heads.size(); ++i) {
    PolicyModel t2 = a;
    t2.critics->q_heads[i] = a.critics->q_target_heads[i];
    EXPECT_TRUE(models_equal(a, t2, &where)) << where;
  }
  // The Q heads are independently initialised.
  EXPECT_NE(a.critics->q_heads[0].layers[0].weight, a.critics->q_heads[1].layers[0].weight);
  // nn.Linear: |w|, |b| <= 1/sqrt(fan_in), and the draws fill that range.
  const LinearWeights& l = a.actor_pretrained.mlp.layers[0];
  const double bound = 1.0 / std::sqrt(static_cast<double>(l.in));
  double max_abs = 0.0;
  for (float w : l.weight) {
    EXPECT_LE(std::fabs(w), bound);
    max_abs = std::max(max_abs, static_cast<double>(std::fabs(w)));
  }
  for (float v : l.bias) EXPECT_LE(std::fabs(v), bound);
  EXPECT_GT(max_abs, 0.8 * bound);
  // Shapes of SPEC 2: [8]^3 residual -> 4 layers; actor input Ta*Da + time_dim + To*Do.
  EXPECT_EQ(a.actor_pretrained.mlp.layers.size(), 4u);
  EXPECT_EQ(l.in, 2 * 2 + 4 + 2 * 3);
  EXPECT_EQ(a.critics->inner_value->mlp.layers[0].in, 2 * 3 + 2 * 2 + 4);
  EXPECT_EQ(a.normalization.obs_min, std::vector<float>(3, -1.0f));
}

TEST(RandomModel, PresetsAreValid) {
  for (const char* name : {"avoid", "lift", "square", "tiny"}) {
    const auto spec = preset_spec(name);
    ASSERT_TRUE(spec) << name;
    std::string error;
    const PolicyModel m = make_random_model(*spec, 1);
    EXPECT_TRUE(validate(m, &error)) << name << ": " << error;
    EXPECT_EQ(m.metadata.task_name, name);
  }
  const auto avoid = *preset_spec("avoid");
  EXPECT_EQ(make_random_model(avoid, 1).actor_pretrained.mlp.layers.size(), 4u);  // SPEC 2
  EXPECT_FALSE(preset_spec("nope"));
  RandomModelSpec bad = avoid;
  bad.mlp_dims = {512, 512};  // residual needs an odd count
  EXPECT_THROW(make_random_model(bad, 1), std::invalid_argument);
}

// The creator a random checkpoint records names this build's version, from include/dia.h,
// the version's one home (it said "dia 0.1.0" at 0.4.0).
TEST(RandomModel, CreatorNamesThisVersion) {
  const std::string version = std::to_string(DIA_VERSION_MAJOR) + "." + std::to_string(DIA_VERSION_MINOR) + "." +
                              std::to_string(DIA_VERSION_PATCH);
  EXPECT_EQ(make_random_model(RandomModelSpec{}, 1).metadata.creator, "dia " + version + " make_random_model");
  for (const char* name : {"avoid", "tiny"})
    EXPECT_EQ(make_random_model(*preset_spec(name), 1).metadata.creator, "dia " + version + " make_random_model");
}

}  // namespace
}  // namespace dia::checkpoint
