// The trainer state's file layer (trainer/finetune/run_state.h): the checksum trailer and
// the byte reader/writer.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "runtime/rng.h"
#include "trainer/finetune/run_state.h"

using namespace dia;
using namespace dia::finetune;

TEST(RunState, ChecksumCatchesEveryByte) {
  // issue 12: every byte of a sealed state file is covered (payload, magic, size, CRC).
  std::vector<uint8_t> payload(300);
  for (size_t i = 0; i < payload.size(); ++i) payload[i] = static_cast<uint8_t>(i * 7 + 3);
  const auto sealed = seal_state(payload);
  ASSERT_EQ(sealed.size(), payload.size() + 20);
  EXPECT_EQ(unseal_state(sealed, "t"), payload);
  for (size_t i = 0; i < sealed.size(); ++i)
    for (uint8_t bit : {uint8_t{0x01}, uint8_t{0x80}}) {
      auto bad = sealed;
      bad[i] ^= bit;
      EXPECT_THROW(unseal_state(bad, "t"), std::runtime_error) << "byte " << i;
    }
  for (size_t cut = 0; cut < sealed.size(); cut += 17)
    EXPECT_THROW(unseal_state(std::vector<uint8_t>(sealed.begin(), sealed.begin() + cut), "t"), std::runtime_error);
  // An unsealed (pre-checksum) file is refused with a message saying so.
  try {
    unseal_state(payload, "old.bin");
    ADD_FAILURE();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no DIA_SUM1 checksum trailer"), std::string::npos) << e.what();
  }
}

TEST(RunState, RoundTripAndTruncation) {
  ByteWriter w;
  w.u64(7);
  w.f64(-2.5);
  w.str("abc");
  w.f32s({1.0f, -0.0f, 3.25f});
  PhiloxStream rng(9, 3);
  rng.next_u32();
  w.rng(rng.state());
  write_file_atomic_bytes("ft_state_test.bin", w.bytes());
  ByteReader r(read_file_bytes("ft_state_test.bin"));
  EXPECT_EQ(r.u64(), 7u);
  EXPECT_EQ(r.f64(), -2.5);
  EXPECT_EQ(r.str(), "abc");
  const auto f = r.f32s();
  ASSERT_EQ(f.size(), 3u);
  EXPECT_TRUE(std::signbit(f[1]));
  PhiloxStream back;
  back.set_state(r.rng());
  EXPECT_EQ(back.next_u32(), rng.next_u32());
  EXPECT_TRUE(r.at_end());
  auto bytes = w.bytes();
  bytes.resize(bytes.size() - 3);
  ByteReader t(bytes);
  t.u64();
  t.f64();
  t.str();
  t.f32s();
  EXPECT_THROW(t.rng(), std::runtime_error);
  for (const auto& e : std::filesystem::directory_iterator("."))  // no "<name>.tmp.XXXXXX" left
    EXPECT_NE(e.path().filename().string().rfind("ft_state_test.bin.tmp", 0), 0u) << e.path();
}
