// Writes the seed corpora of the checkpoint and state harnesses (bench/fuzz/corpus/; the
// committed files were made by this program): small valid inputs that exercise every
// table, so mutations start from deep inside the formats. Usage: make_seeds CORPUS_DIR
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "trainer/finetune/run_state.h"
#include "trainer/finetune/trainer_state.h"

namespace {
void put(const std::string& path, uint8_t control, const std::vector<uint8_t>& bytes) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream f(path, std::ios::binary);
  f.put(static_cast<char>(control));
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!f.flush()) throw std::runtime_error("make_seeds: cannot write " + path);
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
  // A bf16 checkpoint (schema 3, Linear.weight_bf16): control byte 0 runs it in its own
  // format (weights = (0 >> 2) % 3 = checkpoint, bf16), 4 widened to float32 ((4 >> 2) % 3
  // = DIA_WEIGHTS_FP32), 1 as is (no reseal).
  {
    dia::PolicyModel m = dia::checkpoint::make_random_model(tiny, 7);
    if (!dia::checkpoint::convert_to_bf16(&m, nullptr)) return 1;
    const auto bytes = dia::checkpoint::serialize(m);
    put(dir + "/checkpoint/tiny_bf16.bin", 0, bytes);
    put(dir + "/checkpoint/tiny_bf16_as_fp32.bin", 4, bytes);  // (4 >> 2) % 3 = 1: widened
    put(dir + "/checkpoint/tiny_bf16_raw.bin", 1, bytes);
  }
  // A small trainer state in the format the trainer writes (DIA_FT4), from its own encoder.
  dia::finetune::TrainerState st;
  st.itr = 2;
  st.env_steps = 200;
  st.session_counter = 16;
  st.ppo_rng = {7, 0, 3, 1};
  st.q_rng = {7, 1, 3, 1};
  st.vk_rng = {7, 2, 3, 1};
  st.gauss_rng = {7, 3, 3, 1};
  st.scaler = {0.5, 2.0, 10, {0.1, 0.2}};
  st.actor_opt = st.value_opt = {5, {0.1f, 0.2f}, {0.01f, 0.02f}};
  st.q_opt = {st.actor_opt, st.actor_opt};
  st.actor_sched = {1, 0, 100, 1, 1e-3, 5e-4};
  st.critic_sched = {1, 0, 100, 1, 1e-3, 1e-3};
  st.envs_started = true;
  st.carry_obs_raw = {0.5f, -0.25f, 0.1f, 0.2f};
  st.carry_done = {0};
  st.rows.resize(2);
  st.rows[1].itr = 1;
  dia::finetune::QReplayItem q;
  q.n_steps = q.n_envs = 1;
  q.obs = {0.1f, 0.2f, 0.3f, 0.4f};
  q.actions = {0.5f, -0.5f};
  q.rewards = {1.0f};
  q.dones = q.terminated = q.truncated = {0};
  q.last_obs = q.obs;
  st.q_replay = {q};
  st.env_state = std::string("\x01\x02\x03\x04", 4);
  const std::vector<uint8_t> payload = dia::finetune::encode_trainer_state(st);
  put(dir + "/state/ft4_small.bin", 0, payload);
  put(dir + "/state/ft4_small_sealed.bin", 1, dia::finetune::seal_state(payload));
  std::printf("seeds written to %s\n", dir.c_str());
  return 0;
}
