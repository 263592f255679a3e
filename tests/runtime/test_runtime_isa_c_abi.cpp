// DIA_ISA through the C ABI (libdia.so): dia_policy_isa names the path a load picked, the
// variable forces it, and a value that names no path fails dia_policy_load_buffer with
// DIA_ERR_INVALID_ARGUMENT and a message (issue 13 item 1, runtime/isa.h).
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "dia.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"

namespace {

std::vector<uint8_t> small_checkpoint() {
  dia::checkpoint::RandomModelSpec spec;
  spec.mlp_dims = {24, 24, 24};
  return dia::checkpoint::serialize(dia::checkpoint::make_random_model(spec, 6));
}

struct EnvGuard {
  std::string old;
  bool had = false;
  EnvGuard() {
    if (const char* v = std::getenv("DIA_ISA")) had = true, old = v;
  }
  ~EnvGuard() {
    if (had)
      setenv("DIA_ISA", old.c_str(), 1);
    else
      unsetenv("DIA_ISA");
  }
};

TEST(IsaCAbi, PolicyIsaNamesTheForcedPathAndActsAgree) {
  EnvGuard guard;
  const auto bytes = small_checkpoint();
  EXPECT_EQ(dia_policy_isa(nullptr), nullptr);
  unsetenv("DIA_ISA");
  dia_policy* automatic = nullptr;
  ASSERT_EQ(dia_policy_load_buffer(bytes.data(), bytes.size(), &automatic), DIA_OK)
      << dia_last_error_message();
  const std::string best = dia_policy_isa(automatic);
  EXPECT_TRUE(best == "avx512bf16" || best == "avx512" || best == "avx2" || best == "generic") << best;
  dia_policy_free(automatic);

  std::vector<float> reference;
  for (const char* name : {"generic", "avx2", "avx512", "avx512bf16"}) {
    setenv("DIA_ISA", name, 1);
    dia_policy* p = nullptr;
    const dia_status st = dia_policy_load_buffer(bytes.data(), bytes.size(), &p);
    if (st == DIA_ERR_UNSUPPORTED) {  // a path this CPU lacks: refused with a message
      EXPECT_NE(std::strstr(dia_last_error_message(), "does not support"), nullptr)
          << dia_last_error_message();
      continue;
    }
    ASSERT_EQ(st, DIA_OK) << dia_last_error_message();
    EXPECT_STREQ(dia_policy_isa(p), name);
    dia_session_params prm = dia_session_default_params();
    prm.seed = 9;
    prm.deterministic = 0;
    dia_session* s = nullptr;
    ASSERT_EQ(dia_session_create(p, &prm, &s), DIA_OK) << dia_last_error_message();
    std::vector<float> obs(4, 0.3f), act(8);
    ASSERT_EQ(dia_policy_act(s, obs.data(), obs.size(), act.data(), act.size()), DIA_OK);
    if (reference.empty())
      reference = act;
    else
      EXPECT_EQ(std::memcmp(act.data(), reference.data(), act.size() * sizeof(float)), 0) << name;
    dia_session_free(s);
    dia_policy_free(p);
  }
  EXPECT_FALSE(reference.empty());
}

TEST(IsaCAbi, UnknownDiaIsaFailsTheLoad) {
  EnvGuard guard;
  const auto bytes = small_checkpoint();
  setenv("DIA_ISA", "neon", 1);
  dia_policy* p = nullptr;
  EXPECT_EQ(dia_policy_load_buffer(bytes.data(), bytes.size(), &p), DIA_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(p, nullptr);
  EXPECT_NE(std::strstr(dia_last_error_message(), "DIA_ISA='neon'"), nullptr)
      << dia_last_error_message();
}

}  // namespace
