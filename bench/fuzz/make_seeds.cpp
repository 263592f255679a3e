// Writes the seed corpora of the checkpoint and state harnesses (bench/fuzz/corpus/; the
// committed files were made by this program): small valid inputs that exercise every
// table, so mutations start from deep inside the formats. Usage: make_seeds CORPUS_DIR
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "trainer/finetune/run_state.h"

namespace {
void put(const std::string& path, uint8_t control, const std::vector<uint8_t>& bytes) {
  std::ofstream f(path, std::ios::binary);
  f.put(static_cast<char>(control));
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}
}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_seeds CORPUS_DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  using dia::checkpoint::RandomModelSpec;
  auto tiny = *dia::checkpoint::preset_spec("tiny");
  RandomModelSpec critics = tiny;
  critics.with_value = true;
  critics.num_q_heads = 2;
  critics.with_inner_value = true;
  critics.critic_mlp_dims = {8, 8};
  critics.inner_value_time_dim = 4;
  RandomModelSpec clip = tiny;
  clip.final_action_clip_value = 0.5f;
  clip.residual_style = false;
  clip.mlp_dims = {8, 8};
  clip.activation = dia::Activation::kReLU;
  clip.cond_steps = 2;
  const std::vector<std::pair<std::string, RandomModelSpec>> specs = {
      {"tiny", tiny}, {"critics", critics}, {"clip_mlp", clip}};
  for (const auto& [name, spec] : specs) {
    const auto bytes = dia::checkpoint::serialize(dia::checkpoint::make_random_model(spec, 7));
    put(dir + "/checkpoint/" + name + ".bin", 0, bytes);      // even: resealed
    put(dir + "/checkpoint/" + name + "_raw.bin", 1, bytes);  // odd: as is
  }
  // A small DIA_FT2-shaped trainer state (the field order of Finetuner's load_state).
  dia::finetune::ByteWriter w;
  w.u64(0x3254465f414944ull);
  w.i64(2);
  w.i64(200);
  w.u64(16);
  for (int i = 0; i < 4; ++i) w.rng({7, static_cast<uint32_t>(i), 3, 1});
  w.f64(0.5);
  w.f64(2.0);
  w.f64(10);
  w.f64s({0.1, 0.2});
  w.u64(1);  // the harness reads 2 + (this & 7) optimiser states
  for (int i = 0; i < 3; ++i) w.adam({5, {0.1f, 0.2f}, {0.01f, 0.02f}});
  w.sched({1, 0, 100, 1, 1e-3, 5e-4});
  w.sched({1, 0, 100, 1, 1e-3, 1e-3});
  w.u64(1);
  w.f32s({0.5f, -0.25f, 0.1f, 0.2f});
  w.f32s({0.0f});
  w.u64(1);
  w.str("0,100,1.5");
  w.str("{\"itr\": 0}");
  w.str(std::string("\x01\x02\x03\x04", 4));
  put(dir + "/state/ft2_small.bin", 0, w.bytes());
  const auto sealed = dia::finetune::seal_state(w.bytes());
  put(dir + "/state/ft2_small_sealed.bin", 1, sealed);
  std::printf("seeds written to %s\n", dir.c_str());
  return 0;
}
