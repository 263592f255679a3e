// The trainer state's one encoder and decoder (trainer/finetune/trainer_state.h): what
// `dia finetune --resume` reads, and what it refuses.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "trainer/finetune/metrics.h"
#include "trainer/finetune/run_state.h"
#include "trainer/finetune/trainer_state.h"

using namespace dia::finetune;

namespace {
// Every field set, none to its default, so a field the codec forgot shows up.
TrainerState full_state() {
  TrainerState s;
  s.itr = 3;
  s.env_steps = 123456789012LL;
  s.session_counter = 77;
  s.ppo_rng = {11, 1, 5, 2};
  s.q_rng = {11, 2, 6, 3};
  s.vk_rng = {11, 3, 7, 0};
  s.gauss_rng = {11, 4, 8, 1};
  s.scaler = {0.25, 4.0, 30, {1.5, -2.5, 0.125}};
  s.actor_opt = {9, {0.1f, -0.2f}, {0.01f, 0.04f}};
  s.value_opt = {8, {0.3f}, {0.09f}};
  s.q_opt = {{7, {1.0f}, {2.0f}}, {6, {-1.0f}, {3.0f}}};
  s.has_vk_opt = true;
  s.vk_opt = {5, {0.5f, 0.5f, 0.25f}, {0.0625f, 0.25f, 1.0f}};
  s.actor_sched = {2, 1, 100, 1, 1e-4, 5e-5};
  s.critic_sched = {3, 0, 50, 2, 1e-3, 1e-3};
  s.has_authors_state = true;
  s.next_action_counter = 4321;
  s.q_sched = {4, 0, 50, 2, 3e-4, 3e-4};
  s.vk_sched = {5, 0, 50, 2, 1e-3, 1e-3};
  s.noise_rng = {11, 8, 9, 3};
  s.envs_started = true;
  s.carry_obs_raw = {0.5f, -0.25f, 0.75f, 1.0f};
  s.carry_done = {0, 1};
  s.rows.resize(2);
  s.rows[0].itr = 1;
  s.rows[0].train_return = 1.0 / 3;
  s.rows[1].itr = 2;
  s.rows[1].env_steps = 5000000000LL;
  s.rows[1].q_return_corr = 0.875;
  QReplayItem q;
  q.n_steps = 2;
  q.n_envs = 1;
  q.obs = {1, 2, 3, 4};
  q.actions = {0.5f, -0.5f};
  q.rewards = {1, 0};
  q.dones = {0, 1};
  q.terminated = {0, 1};
  q.truncated = {0, 0};
  q.last_obs = {5, 6};
  q.final_obs = {7, 8, 9, 10};
  s.q_replay = {q, q};
  s.env_state = std::string("\x01\x00\x02", 3);
  return s;
}

// The byte offset of the first occurrence of needle in hay (the test's way to find a field).
size_t find(const std::vector<uint8_t>& hay, const std::vector<uint8_t>& needle) {
  for (size_t i = 0; i + needle.size() <= hay.size(); ++i)
    if (std::memcmp(hay.data() + i, needle.data(), needle.size()) == 0) return i;
  return std::string::npos;
}

void expect_refused(const std::vector<uint8_t>& payload, const std::string& message) {
  try {
    decode_trainer_state(payload);
    ADD_FAILURE() << "accepted; expected an error containing '" << message << "'";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(TrainerState, EncodeDecodeEncodeIsByteIdentical) {
  const auto bytes = encode_trainer_state(full_state());
  EXPECT_EQ(std::string(bytes.begin() + 0, bytes.begin() + 7), "DIA_FT5");
  const TrainerState d = decode_trainer_state(bytes);
  EXPECT_TRUE(d.has_authors_state);
  EXPECT_EQ(d.next_action_counter, 4321u);
  EXPECT_EQ(d.noise_rng.block, 9u);
  EXPECT_EQ(encode_trainer_state(d), bytes);
  EXPECT_EQ(d.env_steps, 123456789012LL);
  EXPECT_EQ(d.q_opt.size(), 2u);
  EXPECT_EQ(d.q_replay.size(), 2u);
  EXPECT_EQ(d.carry_done, (std::vector<uint8_t>{0, 1}));
  EXPECT_EQ(d.env_state, std::string("\x01\x00\x02", 3));
  ASSERT_EQ(d.rows.size(), 2u);
  EXPECT_EQ(d.rows[1].env_steps, 5000000000LL);
  EXPECT_EQ(d.rows[0].train_return, 1.0 / 3);  // exact, not the CSV's 9 digits
}

TEST(TrainerState, RefusesOldFormatsAndTrailingBytes) {
  auto bytes = encode_trainer_state(full_state());
  auto old = bytes;
  old[6] = '2';
  expect_refused(old, "DIA_FT2");
  old[6] = '1';
  expect_refused(old, "DIA_FT1");
  old[0] = 'X';
  expect_refused(old, "bad magic");
  bytes.push_back(0);
  expect_refused(bytes, "trailing bytes");
  bytes.resize(bytes.size() - 10);
  expect_refused(bytes, "trainer state");
}

// A flag stored as a float other than 0 or 1, or a fraction in an integer metric, is a
// corrupt file (casting them would be undefined behaviour; the fuzz harness found both).
TEST(TrainerState, RefusesNonFlagsAndNonIntegerMetrics) {
  TrainerState s = full_state();
  s.carry_done = {0, 1};
  auto bytes = encode_trainer_state(s);
  ByteWriter flags;
  flags.f32s({0.0f, 1.0f});
  const size_t at = find(bytes, flags.bytes());
  ASSERT_NE(at, std::string::npos);
  auto bad = bytes;
  const float half = 0.5f;
  std::memcpy(bad.data() + at + 8 + 4, &half, 4);
  expect_refused(bad, "neither 0 nor 1");

  // The second row's itr (2.0) becomes 2.5.
  ByteWriter row;
  std::vector<double> v;
  for (const auto& c : metric_columns()) v.push_back(c.get(s.rows[1]));
  row.f64s(v);
  const size_t r = find(bytes, row.bytes());
  ASSERT_NE(r, std::string::npos);
  bad = bytes;
  const double frac = 2.5;
  std::memcpy(bad.data() + r + 8, &frac, 8);  // itr is the table's first column
  expect_refused(bad, "not an integer");
}

// The rows are stored under their column names: a name this build does not know is refused
// (a newer dia wrote it); a real column the file lacks reads back NaN, an integer one 0.
TEST(TrainerState, RowsAreReadByColumnName) {
  const TrainerState s = full_state();
  const auto bytes = encode_trainer_state(s);
  ByteWriter names, rows;
  names.u64(metric_columns().size());
  for (const auto& c : metric_columns()) names.str(c.name);
  rows.u64(s.rows.size());
  for (const auto& r : s.rows) {
    std::vector<double> v;
    for (const auto& c : metric_columns()) v.push_back(c.get(r));
    rows.f64s(v);
  }
  const size_t at = find(bytes, names.bytes());
  ASSERT_NE(at, std::string::npos);
  const size_t end = at + names.bytes().size() + rows.bytes().size();
  auto splice = [&](const ByteWriter& section) {
    std::vector<uint8_t> out(bytes.begin(), bytes.begin() + static_cast<long>(at));
    out.insert(out.end(), section.bytes().begin(), section.bytes().end());
    out.insert(out.end(), bytes.begin() + static_cast<long>(end), bytes.end());
    return out;
  };
  // An older file: two columns, in another order.
  ByteWriter two;
  two.u64(2);
  two.str("q_return_corr");
  two.str("itr");
  two.u64(1);
  two.f64s({0.5, 4});
  const TrainerState d = decode_trainer_state(splice(two));
  ASSERT_EQ(d.rows.size(), 1u);
  EXPECT_EQ(d.rows[0].itr, 4);
  EXPECT_EQ(d.rows[0].q_return_corr, 0.5);
  EXPECT_TRUE(std::isnan(d.rows[0].train_return));
  EXPECT_EQ(d.rows[0].env_steps, 0);
  // A newer file's metric.
  ByteWriter newer;
  newer.u64(2);
  newer.str("itr");
  newer.str("z_new_metric");
  newer.u64(0);
  expect_refused(splice(newer), "unknown metric 'z_new_metric'");
  // No itr column.
  ByteWriter no_itr;
  no_itr.u64(1);
  no_itr.str("q_return_corr");
  no_itr.u64(0);
  expect_refused(splice(no_itr), "no itr column");
}

TEST(TrainerState, IntegerMetricsTakeOnlyIntegers) {
  IterationMetrics m;
  EXPECT_THROW(set_metric(m, "itr", std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
  EXPECT_THROW(set_metric(m, "itr", 3e9), std::invalid_argument);
  EXPECT_THROW(set_metric(m, "env_steps", 1e300), std::invalid_argument);
  set_metric(m, "env_steps", 9007199254740992.0);
  EXPECT_EQ(m.env_steps, 9007199254740992LL);
  set_metric(m, "train_return", std::numeric_limits<double>::quiet_NaN());  // a real column may be NaN
  EXPECT_TRUE(std::isnan(m.train_return));
}
