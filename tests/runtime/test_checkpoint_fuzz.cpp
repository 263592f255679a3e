// Mutation fuzzing of the loader (issue 2, section 6: at least 10,000 mutated buffers,
// run again under ASan+UBSan). Deterministic: a fixed Philox seed.
//
// Half the mutants keep their corrupted checksum and must all be rejected. The other half
// are "resealed" (checksum recomputed) whenever they still pass the FlatBuffers Verifier, so
// that structurally odd but verifiable buffers reach the decoder and the semantic checks;
// those may be accepted only if what they decode to is a valid model.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/rng.h"
#include "test_checkpoint_common.h"

namespace dia::checkpoint {
namespace {

using testing::AlignedBytes;

constexpr int kMutants = 12000;

// Values that break naive readers: offsets at or past the end, sign bits, NaN/Inf bits.
uint32_t extreme_word(PhiloxStream& rng, size_t size) {
  const uint32_t table[] = {0u,
                            1u,
                            0xFFFFFFFFu,
                            0x7FFFFFFFu,
                            0x80000000u,
                            0x7FC00000u,
                            0x7F800000u,
                            0xFF800000u,
                            0x00010000u,
                            0x40000000u,
                            static_cast<uint32_t>(size),
                            static_cast<uint32_t>(size - 4),
                            static_cast<uint32_t>(size + 4),
                            0xFFFFu,
                            4u,
                            8u};
  return table[rng.below(sizeof table / sizeof table[0])];
}

std::vector<uint8_t> mutate(const std::vector<uint8_t>& src, PhiloxStream& rng) {
  std::vector<uint8_t> b = src;
  const int kind = static_cast<int>(rng.below(6));
  const auto n = static_cast<uint32_t>(b.size());
  switch (kind) {
    case 0: {  // 1..8 bit flips
      const int flips = 1 + static_cast<int>(rng.below(8));
      for (int i = 0; i < flips; ++i) b[rng.below(n)] ^= static_cast<uint8_t>(1u << rng.below(8));
      break;
    }
    case 1:  // truncation
      b.resize(rng.below(n));
      break;
    case 2: {  // 1..4 aligned 4-byte words overwritten with extreme values
      const int words = 1 + static_cast<int>(rng.below(4));
      for (int i = 0; i < words; ++i) {
        const uint32_t at = rng.below(n / 4) * 4;
        const uint32_t v = extreme_word(rng, b.size());
        std::memcpy(b.data() + at, &v, 4);
      }
      break;
    }
    case 3: {  // a chunk copied over another place (same length)
      const uint32_t len = 1 + rng.below(std::min<uint32_t>(n / 2, 256));
      const uint32_t from = rng.below(n - len), to = rng.below(n - len);
      std::memmove(b.data() + to, src.data() + from, len);
      break;
    }
    case 4: {  // a chunk duplicated in place (the buffer grows)
      const uint32_t len = 1 + rng.below(std::min<uint32_t>(n / 2, 256));
      const uint32_t from = rng.below(n - len);
      b.insert(b.begin() + from, src.begin() + from, src.begin() + from + len);
      break;
    }
    default: {  // random bytes over a random span
      const uint32_t len = 1 + rng.below(32);
      const uint32_t at = rng.below(n - len);
      for (uint32_t i = 0; i < len; ++i) b[at + i] = static_cast<uint8_t>(rng.next_u32());
      break;
    }
  }
  return b;
}

TEST(CheckpointFuzz, TwelveThousandMutantsNeverCrashAndBadOnesAreRejected) {
  const PolicyModel model = testing::small_full_model(21);
  const std::vector<uint8_t> original = serialize(model);
  PhiloxStream rng(0xD1A, 7);
  int resealed = 0, resealed_accepted = 0, reached_semantics = 0, unsealed_rejected = 0;
  for (int i = 0; i < kMutants; ++i) {
    const std::vector<uint8_t> mutant = mutate(original, rng);
    AlignedBytes a(mutant);
    const bool try_reseal = (i % 2) == 1;
    const bool sealed = try_reseal && detail::reseal(a.data(), a.size);
    resealed += sealed;
    PolicyModel out;
    std::string error;
    const bool ok = parse(a.data(), a.size, &out, &error);
    if (!ok) {
      ASSERT_FALSE(error.empty()) << "mutant " << i;
    }
    if (!sealed) {
      if (mutant == original) continue;  // e.g. a word overwritten with its own value
      ASSERT_FALSE(ok) << "mutant " << i << " with a stale checksum was accepted";
      ++unsealed_rejected;
    } else if (ok) {
      // Accepted after resealing: it must be a model that validates and writes back.
      ++resealed_accepted;
      std::string verror;
      ASSERT_TRUE(validate(out, &verror)) << "mutant " << i << ": " << verror;
      PolicyModel again;
      const std::vector<uint8_t> rewritten = serialize(out);
      ASSERT_TRUE(parse(rewritten.data(), rewritten.size(), &again, &verror)) << verror;
      ASSERT_TRUE(models_equal(out, again));
    } else if (error.find("FlatBuffers verification") == std::string::npos &&
               error.find("checksum") == std::string::npos) {
      ++reached_semantics;
    }
  }
  std::printf(
      "mutants %d: unsealed rejected %d, resealed %d (accepted %d, rejected by the "
      "decoder/semantic checks %d)\n",
      kMutants, unsealed_rejected, resealed, resealed_accepted, reached_semantics);
  // The fuzz must not be vacuous: mutants reached every stage.
  EXPECT_GT(unsealed_rejected, kMutants / 3);
  EXPECT_GT(resealed, 500);
  EXPECT_GT(reached_semantics, 100);
}

}  // namespace
}  // namespace dia::checkpoint
