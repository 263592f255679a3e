// Reproducers of issue 12's runtime failures, through the real libdia.so (and the C++
// Session for the stream position): the non-finite guard (load refuses what overflows,
// act never returns DIA_OK with NaN/Inf), non-regular and oversized checkpoint files, and
// larger (future) dia_session_params. Also run in the ASan+UBSan tree.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "dia.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "runtime/policy.h"

namespace {

using dia::checkpoint::Limits;

dia::PolicyModel small_model() {
  dia::checkpoint::RandomModelSpec spec;
  spec.mlp_dims = {32, 32, 32};  // residual: 4 Linear layers
  spec.denoising_steps = 6;
  spec.ft_denoising_steps = 3;
  return dia::checkpoint::make_random_model(spec, 11);
}

// serialize() refuses invalid models, so crafted ones go through serialize_unchecked.
std::vector<uint8_t> bytes_of(const dia::PolicyModel& m) {
  return dia::checkpoint::detail::serialize_unchecked(m);
}

dia_status load(const dia::PolicyModel& m, dia_policy** p) {
  const std::vector<uint8_t> b = bytes_of(m);
  return dia_policy_load_buffer(b.data(), b.size(), p);
}

std::string temp_dir() {
  const char* base = std::getenv("TMPDIR");
  std::string t = std::string(base && *base ? base : "/tmp") + "/dia_rel_XXXXXX";
  if (!mkdtemp(t.data())) return "";
  return t;
}

// Multiplies every weight of both actors' MLPs by f (still finite, still under the load
// bound when f * |w| <= 1e15): a network that overflows float32 while acting.
void scale_actor_weights(dia::PolicyModel& m, float f) {
  for (auto* a : {&m.actor_pretrained, &m.actor_finetuned})
    for (auto& l : a->mlp.layers)
      for (float& w : l.weight) w *= f;
}

// ---- load half of the guard -----------------------------------------------------------

TEST(NonFiniteGuard, ExtremeNormalizationBoundsRefusedAtLoad) {
  // issue 12 #2: +-3.4e38 bounds loaded and acted with DIA_OK and NaN output.
  for (int which = 0; which < 2; ++which) {
    dia::PolicyModel m = small_model();
    auto& lo = which ? m.normalization.action_min : m.normalization.obs_min;
    auto& hi = which ? m.normalization.action_max : m.normalization.obs_max;
    lo[0] = -3.4e38f;
    hi[0] = 3.4e38f;
    dia_policy* p = nullptr;
    EXPECT_EQ(load(m, &p), DIA_ERR_BAD_CHECKPOINT) << dia_last_error_message();
    EXPECT_EQ(p, nullptr);
    EXPECT_NE(std::strstr(dia_last_error_message(), which ? "action_min[0]" : "obs_min[0]"), nullptr)
        << dia_last_error_message();
    dia_policy_free(p);
  }
}

TEST(NonFiniteGuard, HugeWeightsRefusedAtLoad) {
  // issue 12 #2: weights of 3e38 gave NaN actions for obs = 0 with DIA_OK.
  dia::PolicyModel m = small_model();
  m.actor_pretrained.mlp.layers[1].weight[7] = 3e38f;
  dia_policy* p = nullptr;
  EXPECT_EQ(load(m, &p), DIA_ERR_BAD_CHECKPOINT);
  EXPECT_NE(std::strstr(dia_last_error_message(), "actor_pretrained.mlp.layers[1].weight[7]"), nullptr)
      << dia_last_error_message();
  EXPECT_NE(std::strstr(dia_last_error_message(), "exceeds"), nullptr) << dia_last_error_message();
  dia_policy_free(p);
  // The bound is inclusive and applies to clip values too.
  dia::PolicyModel ok = small_model();
  ok.actor_finetuned.mlp.layers[0].bias[0] = Limits::kMaxMagnitude;
  EXPECT_EQ(load(ok, &p), DIA_OK) << dia_last_error_message();
  dia_policy_free(p);
  p = nullptr;
  dia::PolicyModel clip = small_model();
  clip.ddpm.denoised_clip_value = 1e30f;
  EXPECT_EQ(load(clip, &p), DIA_ERR_BAD_CHECKPOINT);
  EXPECT_NE(std::strstr(dia_last_error_message(), "denoised_clip_value"), nullptr);
  // serialize() (the trainer's writer) refuses the same models.
  EXPECT_THROW(dia::checkpoint::serialize(m), std::invalid_argument);
}

// ---- act half of the guard -------------------------------------------------------------

TEST(NonFiniteGuard, OverflowingNetworkGivesNonFiniteStatusNotOk) {
  dia::PolicyModel m = small_model();
  scale_actor_weights(m, 1e14f);  // |w| <= ~2e13: passes load; 4 layers overflow float32
  dia_policy* p = nullptr;
  ASSERT_EQ(load(m, &p), DIA_OK) << dia_last_error_message();
  dia_session_params sp = dia_session_default_params();
  sp.max_batch = 2;
  dia_session* s = nullptr;
  ASSERT_EQ(dia_session_create(p, &sp, &s), DIA_OK);
  std::vector<float> obs(2 * 4, 0.0f), act(2 * 8), chain(2 * 4 * 8);
  EXPECT_EQ(dia_policy_act(s, obs.data(), 4, act.data(), 8), DIA_ERR_NON_FINITE);
  EXPECT_NE(std::strstr(dia_last_error_message(), "overflowed"), nullptr) << dia_last_error_message();
  EXPECT_EQ(dia_policy_act_chain(s, obs.data(), 4, act.data(), 8, chain.data(), 32), DIA_ERR_NON_FINITE);
  EXPECT_EQ(dia_policy_act_batch(s, 2, obs.data(), 8, act.data(), 16, nullptr, 0), DIA_ERR_NON_FINITE);
  dia_session_free(s);
  dia_policy_free(p);
}

TEST(NonFiniteGuard, StreamAdvancesAfterOutputOverflow) {
  // dia.h: an output overflow consumes the call's noise (counter += n); an obs error does not.
  dia::PolicyModel m = small_model();
  scale_actor_weights(m, 1e14f);
  std::string err;
  auto policy = dia::Policy::create(m, &err);
  ASSERT_TRUE(policy) << err;
  dia::SessionOptions o;
  o.max_batch = 3;
  dia::Session s(*policy, o);
  std::vector<float> obs(3 * 4, 0.0f), act(3 * 8);
  EXPECT_EQ(s.act(obs.data(), act.data()), dia::Status::kNonFinite);
  EXPECT_EQ(s.counter(), 1u);
  EXPECT_EQ(s.act_batch(3, obs.data(), act.data(), nullptr), dia::Status::kNonFinite);
  EXPECT_EQ(s.counter(), 4u);
  obs[1] = NAN;
  EXPECT_EQ(s.act(obs.data(), act.data()), dia::Status::kNonFinite);
  EXPECT_EQ(s.counter(), 4u);
  // A sane model through the same path: DIA_OK and finite.
  auto sane = dia::Policy::create(small_model(), &err);
  ASSERT_TRUE(sane) << err;
  dia::Session ss(*sane, o);
  obs[1] = 0.0f;
  ASSERT_EQ(ss.act_batch(3, obs.data(), act.data(), nullptr), dia::Status::kOk);
  for (float v : act) EXPECT_TRUE(std::isfinite(v));
}

// ---- files ---------------------------------------------------------------------------

TEST(CheckpointFiles, FifoIsRefusedWithoutBlocking) {
  // issue 12 #5: a FIFO given as a checkpoint hung the loader. The load runs in a child so
  // a hang fails this test after 10 s instead of blocking ctest.
  const std::string dir = temp_dir();
  ASSERT_FALSE(dir.empty());
  const std::string fifo = dir + "/policy.dia";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    dia_policy* p = nullptr;
    const dia_status st = dia_policy_load_file(fifo.c_str(), &p);
    const bool ok = st == DIA_ERR_IO && std::strstr(dia_last_error_message(), "not a regular file");
    std::fprintf(stderr, "child: %s: %s\n", dia_status_string(st), dia_last_error_message());
    _exit(ok ? 0 : 1);
  }
  int status = 0;
  bool done = false;
  for (int i = 0; i < 100 && !done; ++i) {
    done = waitpid(pid, &status, WNOHANG) == pid;
    if (!done) usleep(100 * 1000);
  }
  if (!done) {
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
  }
  EXPECT_TRUE(done) << "dia_policy_load_file blocked on a FIFO";
  if (done) {
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  }
  unlink(fifo.c_str());
  rmdir(dir.c_str());
}

TEST(CheckpointFiles, OversizedSparseFileRefusedBySize) {
  // issue 12 #5: a 2 GB sparse file was read in full before rejection. A file one byte
  // over Limits::kMaxFileBytes is refused from its size: the message says so (a read-first
  // loader fails later with a verifier message instead).
  const std::string dir = temp_dir();
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/huge.dia";
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(ftruncate(fd, static_cast<off_t>(Limits::kMaxFileBytes + 1)), 0);
  ::close(fd);
  dia_policy* p = nullptr;
  EXPECT_EQ(dia_policy_load_file(path.c_str(), &p), DIA_ERR_BAD_CHECKPOINT);
  EXPECT_NE(std::strstr(dia_last_error_message(), "larger than any valid checkpoint"), nullptr)
      << dia_last_error_message();
  EXPECT_NE(std::strstr(dia_last_error_message(), path.c_str()), nullptr);
  dia::PolicyModel m;
  std::string err;
  EXPECT_FALSE(dia::checkpoint::read_file(path, &m, &err));
  EXPECT_NE(err.find("larger than any valid checkpoint"), std::string::npos) << err;
  unlink(path.c_str());
  rmdir(dir.c_str());
}

TEST(CheckpointFiles, DirectoryIsRefused) {
  const std::string dir = temp_dir();
  ASSERT_FALSE(dir.empty());
  dia_policy* p = nullptr;
  EXPECT_EQ(dia_policy_load_file(dir.c_str(), &p), DIA_ERR_IO);
  EXPECT_NE(std::strstr(dia_last_error_message(), "not a regular file"), nullptr) << dia_last_error_message();
  rmdir(dir.c_str());
}

// ---- session params from a newer header ------------------------------------------------

TEST(SessionParams, LargerStructAcceptedWhenTailIsZero) {
  // issue 12 #5: struct_size had to match exactly, so a program built against a future
  // dia.h (appended fields) failed against this library.
  const std::vector<uint8_t> b = bytes_of(small_model());
  dia_policy* p = nullptr;
  ASSERT_EQ(dia_policy_load_buffer(b.data(), b.size(), &p), DIA_OK);
  struct Future {
    dia_session_params base;
    uint64_t new_field_a;
    uint32_t new_field_b;
    uint32_t pad;
  } f;
  std::memset(&f, 0, sizeof f);
  f.base = dia_session_default_params();
  f.base.struct_size = sizeof f;
  f.base.max_batch = 2;
  dia_session* s = nullptr;
  EXPECT_EQ(dia_session_create(p, &f.base, &s), DIA_OK) << dia_last_error_message();
  ASSERT_NE(s, nullptr);
  std::vector<float> obs(4, 0.0f), act(8);
  EXPECT_EQ(dia_policy_act(s, obs.data(), 4, act.data(), 8), DIA_OK);
  dia_session_free(s);
  s = nullptr;
  f.new_field_b = 1;  // a feature this library does not have
  EXPECT_EQ(dia_session_create(p, &f.base, &s), DIA_ERR_UNSUPPORTED);
  EXPECT_EQ(s, nullptr);
  EXPECT_NE(std::strstr(dia_last_error_message(), "nonzero"), nullptr) << dia_last_error_message();
  f.new_field_b = 0;
  f.base.struct_size = size_t{1} << 20;  // implausible: not read
  EXPECT_EQ(dia_session_create(p, &f.base, &s), DIA_ERR_SIZE_MISMATCH);
  dia_policy_free(p);
}

}  // namespace
