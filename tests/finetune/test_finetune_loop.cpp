// The DPPO/DIA loop on Avoid with a tiny BC policy: alpha = 0 reproduces DPPO exactly,
// resume continues exactly, the ablation switches run, and a short run improves on BC.
#include <gtest/gtest.h>

#include <algorithm>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "ft_test_util.h"
#include "trainer/finetune/evaluate.h"
#include "trainer/finetune/finetune.h"
#include "trainer/finetune/metrics.h"
#include "trainer/finetune/run_state.h"
#include "trainer/finetune/trainer_state.h"
#include "trainer/nn/replicas.h"

using namespace dia;
using namespace dia::finetune;

namespace {

std::string small_yaml(const std::string& method, const std::string& logdir, const std::string& extra = "",
                       bool v2 = false) {
  return fttest::small_avoid_yaml(method, logdir, extra, v2);
}

FinetuneConfig load(const std::string& yaml, const std::vector<std::string>& ov = {}) {
  auto c = config::Config::from_string(yaml, ov);
  return load_finetune_config(c);
}

std::vector<IterationMetrics> run_metrics(const std::string& yaml, const std::vector<std::string>& ov = {}) {
  const auto cfg = load(yaml, ov);
  Finetuner ft(cfg, fttest::small_avoid_bc(), yaml);
  FinetuneOptions o;
  o.progress = false;
  o.plot = false;
  ft.run(o);
  return ft.metrics();
}

std::vector<std::string> run_rows(const std::string& yaml, const std::vector<std::string>& ov = {}) {
  std::vector<std::string> rows;
  for (const auto& m : run_metrics(yaml, ov)) rows.push_back(m.json_without_times());
  return rows;
}

// "name=value ..." over the non-time metrics not in skip, to compare rows by name.
std::string metrics_except(const IterationMetrics& m, const std::vector<std::string>& skip) {
  std::string s;
  for (const auto& name : metric_names_without_times())
    if (std::find(skip.begin(), skip.end(), name) == skip.end()) s += name + "=" + format_real(metric(m, name)) + " ";
  return s;
}

}  // namespace

// In both recipes: the authors' (critics fitted before the PPO update, a' sampled from a
// session of its own) and v2 (critics after it).
class AlphaZeroIsDppo : public ::testing::TestWithParam<bool> {};
TEST_P(AlphaZeroIsDppo, InEveryMetric) {
  const bool v2 = GetParam();
  const auto dppo = run_metrics(small_yaml("dppo", "ft_run_dppo", "", v2));
  const auto dia0 = run_metrics(small_yaml("dia", "ft_run_dia0", "", v2), {"dia.alpha=0"});
  const auto dia5 = run_metrics(small_yaml("dia", "ft_run_dia5", "", v2), {"dia.alpha=0.5"});
  ASSERT_EQ(dppo.size(), 3u);
  ASSERT_EQ(dia0.size(), 3u);
  ASSERT_EQ(dia5.size(), 3u);
  // The DIA rows carry inner-advantage and Q/V_k figures DPPO has not; every other metric
  // (rollout, eval, PPO and V figures, learning rates) must agree.
  auto shared = [](const IterationMetrics& m) {
    return metrics_except(m, {"adv_in_std", "c_b", "adv_in_out_corr", "q_return_corr", "q_sd_ratio", "q_loss",
                              "vk_loss"});
  };
  EXPECT_TRUE(std::isnan(metric(dppo[1], "adv_in_std")));  // DPPO has no inner advantages
  EXPECT_FALSE(std::isnan(metric(dia0[2], "q_loss")));      // DIA's critics are trained
  for (size_t i = 0; i < dppo.size(); ++i) EXPECT_EQ(shared(dppo[i]), shared(dia0[i])) << "iteration " << i;
  // And alpha matters: with 0.5 the actor updates differ from iteration 1 (after warm-up).
  EXPECT_NE(shared(dppo[2]), shared(dia5[2]));
}
INSTANTIATE_TEST_SUITE_P(FinetuneLoop, AlphaZeroIsDppo, ::testing::Values(false, true),
                         [](const auto& info) { return info.param ? "V2" : "Authors"; });

namespace {
// A 4-iteration run, and a run of the same config stopped after 2 iterations and resumed
// with Finetuner::resume (a fresh trainer and fresh envs, from the run directory only),
// must give identical metric rows (wall times excluded).
std::vector<std::string> resume_equals_uninterrupted(const std::string& tag, std::vector<std::string> ov,
                                                     bool v2 = false) {
  namespace fs = std::filesystem;
  const std::string full_dir = "ft_run_full" + tag, part_dir = "ft_run_resumed" + tag;
  fs::remove_all(full_dir);
  fs::remove_all(part_dir);
  ov.push_back("train.n_train_itr=4");
  const auto full = run_rows(small_yaml("dia", full_dir, "", v2), ov);
  {
    const auto yaml = small_yaml("dia", part_dir, "", v2);
    auto cfg = load(yaml, ov);
    auto c = config::Config::from_string(yaml, ov);
    Finetuner ft(cfg, fttest::small_avoid_bc(), c.dump());
    FinetuneOptions o;
    o.progress = false;
    o.plot = false;
    o.stop_after = 2;  // "killed" after two iterations
    ft.run(o);
    EXPECT_EQ(ft.next_iteration(), 2);
  }
  auto ft = Finetuner::resume(part_dir);
  EXPECT_EQ(ft->next_iteration(), 2);
  FinetuneOptions o;
  o.progress = false;
  o.plot = false;
  ft->run(o);
  EXPECT_EQ(ft->metrics().size(), full.size());
  for (size_t i = 0; i < full.size() && i < ft->metrics().size(); ++i)
    EXPECT_EQ(ft->metrics()[i].json_without_times(), full[i]) << tag << " row " << i;
  return full;
}
}  // namespace

// Issue 10: the trainer's threads split every batch into fixed chunks whose results are
// combined in chunk order, so the metric rows (every column but the wall times) are the
// same bits with 1 and 2 trainer threads, for DPPO and for DIA (whose Q heads also run in
// parallel). The configuration has more decisions per minibatch (25) than chunks.
TEST(FinetuneLoop, MetricRowsIndependentOfTrainerThreadCount) {
  for (const std::string method : {"dppo", "dia"}) {
    const std::string dir = (std::filesystem::temp_directory_path() / ("dia_ft_threads_" + method)).string();
    const std::string yaml = small_yaml(method, dir, method == "dia" ? "  alpha: 0.5\n" : "");
    const auto one = run_rows(yaml, {"train.n_threads=1"});
    const auto two = run_rows(yaml, {"train.n_threads=2"});
    ASSERT_EQ(one.size(), 3u);
    ASSERT_EQ(one.size(), two.size());
    for (size_t i = 0; i < one.size(); ++i) EXPECT_EQ(one[i], two[i]) << method << " row " << i;
    std::filesystem::remove_all(dir);
  }
}

// The same with minibatches wide enough (20,000 pairs; V_k's 4,000 decisions x 6 positions)
// for the actor and V_k to take more than nn::kChunks chunks (nn::chunks_for: 8).
TEST(FinetuneLoop, MetricRowsIndependentOfTrainerThreadCountWithManyChunks) {
  ASSERT_EQ(nn::chunks_for(20000, 1), 2 * nn::kChunks);
  const std::vector<std::string> wide = {"env.n_envs=40", "train.n_steps=100", "train.batch_size=20000",
                                         "train.n_train_itr=2", "train.update_epochs=2",
                                         "dia.v_inner_minibatch_size=4000"};
  for (const std::string method : {"dppo", "dia"}) {
    const std::string dir = (std::filesystem::temp_directory_path() / ("dia_ft_wide_" + method)).string();
    const std::string yaml = small_yaml(method, dir, method == "dia" ? "  alpha: 0.5\n" : "");
    auto with = [&](const std::string& threads) {
      auto ov = wide;
      if (method == "dppo") ov.pop_back();
      ov.push_back(threads);
      return run_rows(yaml, ov);
    };
    const auto one = with("train.n_threads=1");
    const auto two = with("train.n_threads=2");
    ASSERT_EQ(one.size(), 2u);
    ASSERT_EQ(one.size(), two.size());
    for (size_t i = 0; i < one.size(); ++i) EXPECT_EQ(one[i], two[i]) << method << " row " << i;
    std::filesystem::remove_all(dir);
  }
}

TEST(FinetuneLoop, ResumeEqualsUninterrupted) { resume_equals_uninterrupted("", {}); }
TEST(FinetuneLoop, ResumeEqualsUninterruptedV2) { resume_equals_uninterrupted("_v2", {}, true); }
// The noise control's stream is part of the trainer state too.
TEST(FinetuneLoop, ResumeEqualsUninterruptedNoiseControl) {
  resume_equals_uninterrupted("_noise", {"dia.inner_deltas=noise"});
}

// The Q replay (dia.q_replay_iterations) is part of the trainer state: a run resumed after
// iteration 2 replays the same two earlier iterations as the uninterrupted one.
TEST(FinetuneLoop, ResumeEqualsUninterruptedWithQReplay) {
  resume_equals_uninterrupted("_replay", {"dia.q_replay_iterations=3"}, true);
}

// Without reset_at_iteration the envs' episodes carry over from one iteration to the next,
// so the trainer state must hold the environments (VecEnv::save_state). 30-step episodes
// and 100 env steps per iteration: episodes straddle iterations, and the state saved after
// iteration 2 (200 steps) is 20 steps into env episode 6 (its auto-resets' episode index
// included).
TEST(FinetuneLoop, ResumeEqualsUninterruptedWithoutResetAtIteration) {
  const auto rows =
      resume_equals_uninterrupted("_noreset", {"env.reset_at_iteration=false", "env.max_episode_steps=30"});
  ASSERT_EQ(rows.size(), 4u);
  // Episodes complete inside iterations (the rows carry returns), and the run differs from
  // one that resets at every iteration.
  EXPECT_NE(rows[3].find("\"train_episodes\":"), std::string::npos);
  EXPECT_EQ(rows[3].find("\"train_episodes\":0,"), std::string::npos) << rows[3];
  const auto reset_rows = run_rows(small_yaml("dia", "ft_run_reset30"),
                                   {"env.max_episode_steps=30", "train.n_train_itr=2"});
  ASSERT_EQ(reset_rows.size(), 2u);
  EXPECT_EQ(rows[0], reset_rows[0]);  // the first iteration starts from reset_all either way
  EXPECT_NE(rows[1], reset_rows[1]);
}

// A state file of the previous format (DIA_FT1, no env state) or with a damaged env state
// is refused with a message saying so, not resumed into garbage.
TEST(FinetuneLoop, ResumeRejectsOldOrDamagedState) {
  namespace fs = std::filesystem;
  const std::string dir = "ft_run_badstate";
  fs::remove_all(dir);
  const std::vector<std::string> ov = {"train.n_train_itr=3", "env.reset_at_iteration=false"};
  {
    const auto yaml = small_yaml("dia", dir);
    auto c = config::Config::from_string(yaml, ov);
    Finetuner ft(load(yaml, ov), fttest::small_avoid_bc(), c.dump());
    FinetuneOptions o;
    o.progress = false;
    o.plot = false;
    o.stop_after = 1;
    ft.run(o);
  }
  const std::string state = dir + "/checkpoint/state_1.bin";
  // The payload, resealed after each mutation so the mutation reaches the field checks
  // (the checksum itself is tested below and in RunState.ChecksumCatchesEveryByte).
  const auto good = read_state_file(state);
  auto expect_error = [&](const std::vector<uint8_t>& bytes, const std::string& needle) {
    write_state_file(state, bytes);
    try {
      Finetuner::resume(dir);
      ADD_FAILURE() << "resumed from a bad state (" << needle << ")";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  auto old = good;
  old[6] = '1';  // "DIA_FT2" -> "DIA_FT1"
  expect_error(old, "DIA_FT1");
  auto damaged = good;
  damaged[damaged.size() - 400] ^= 0x40;  // inside the env state (before DIA_FT5's ~140-byte tail)
  expect_error(damaged, "checksum");
  expect_error(std::vector<uint8_t>(good.begin(), good.end() - 5), "truncated");
  // issue 12: a byte flipped outside the env state, NOT resealed: the file checksum.
  auto raw = seal_state(good);
  raw[16] ^= 0x01;  // env_steps' low byte: used to resume with rc 0 and different metrics
  write_file_atomic_bytes(state, raw);
  try {
    Finetuner::resume(dir);
    ADD_FAILURE() << "resumed from a state with a flipped byte";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("checksum mismatch"), std::string::npos) << e.what();
  }
  write_state_file(state, good);
  EXPECT_EQ(Finetuner::resume(dir)->next_iteration(), 1);
}

// The trainer state keeps the metric rows as numbers (DIA_FT4 on): a resumed run has every
// value bit for bit. A state of format DIA_FT3 (rows as CSV and JSON text, no authors'
// state) of a v2 run still resumes, with the rows its text held, and runs on; an authors'
// run refuses it.
TEST(FinetuneLoop, ResumeKeepsMetricRowsAndReadsFt3) {
  namespace fs = std::filesystem;
  const std::string dir = "ft_run_ft3";
  fs::remove_all(dir);
  const std::vector<std::string> ov = {"train.n_train_itr=2"};
  FinetuneOptions o;
  o.progress = false;
  o.plot = false;
  IterationMetrics first;
  {
    const auto yaml = small_yaml("dia", dir, "", true);
    auto c = config::Config::from_string(yaml, ov);
    Finetuner ft(load(yaml, ov), fttest::small_avoid_bc(), c.dump());
    o.stop_after = 1;
    ft.run(o);
    ASSERT_EQ(ft.metrics().size(), 1u);
    first = ft.metrics()[0];
  }
  {
    const auto ft = Finetuner::resume(dir);
    ASSERT_EQ(ft->metrics().size(), 1u);
    for (const auto& c : metric_columns()) {
      const double want = c.get(first), got = c.get(ft->metrics()[0]);
      if (std::isnan(want)) EXPECT_TRUE(std::isnan(got)) << c.name;
      else EXPECT_EQ(got, want) << c.name;  // exact, not rounded to the CSV's 9 digits
    }
  }
  // Rewrite the state as DIA_FT3: its rows section was the row count, then each row's
  // csv_row() and json() text; everything around it is unchanged.
  const std::string state = dir + "/checkpoint/state_1.bin";
  const auto v5 = read_state_file(state);
  ASSERT_EQ(v5[6], '5');
  // A real run's state: the one decoder and encoder give its bytes back unchanged.
  const TrainerState decoded = decode_trainer_state(v5);
  EXPECT_EQ(encode_trainer_state(decoded), v5);
  // Its DIA_FT4 form: without the authors' state at the end.
  ByteWriter tail;
  tail.u64(decoded.next_action_counter);
  tail.sched(decoded.q_sched);
  tail.sched(decoded.vk_sched);
  tail.rng(decoded.noise_rng);
  std::vector<uint8_t> v4(v5.begin(), v5.end() - static_cast<long>(tail.bytes().size()));
  v4[6] = '4';
  ByteWriter names;
  names.u64(metric_columns().size());
  for (const auto& c : metric_columns()) names.str(c.name);
  const auto at = std::search(v4.begin(), v4.end(), names.bytes().begin(), names.bytes().end());
  ASSERT_NE(at, v4.end());
  ByteWriter rows_v4, rows_v3;
  rows_v4.u64(1);
  std::vector<double> values;
  for (const auto& c : metric_columns()) values.push_back(c.get(first));
  rows_v4.f64s(values);
  const auto rows_at = at + static_cast<long>(names.bytes().size());
  ASSERT_TRUE(std::equal(rows_v4.bytes().begin(), rows_v4.bytes().end(), rows_at));
  rows_v3.u64(1);
  rows_v3.str(first.csv_row());
  rows_v3.str(first.json());
  std::vector<uint8_t> v3(v4.begin(), at);
  v3.insert(v3.end(), rows_v3.bytes().begin(), rows_v3.bytes().end());
  v3.insert(v3.end(), rows_at + static_cast<long>(rows_v4.bytes().size()), v4.end());
  v3[6] = '3';
  write_state_file(state, v3);
  const auto ft = Finetuner::resume(dir);
  ASSERT_EQ(ft->metrics().size(), 1u);
  EXPECT_EQ(ft->metrics()[0].csv_row(), first.csv_row());
  o.stop_after = -1;
  ft->run(o);
  EXPECT_EQ(ft->next_iteration(), 2);
  EXPECT_EQ(ft->metrics().size(), 2u);
  // ... and the state it wrote is DIA_FT5.
  EXPECT_EQ(read_state_file(dir + "/checkpoint/state_2.bin")[6], '5');
  // An authors'-recipe run cannot continue from a state without its a' sampler and schedules.
  write_state_file(state, v4);
  {
    std::ofstream latest(dir + "/checkpoint/latest");
    latest << "1\n";
  }
  std::string text;
  {
    std::ifstream f(dir + "/config.yaml");
    text.assign(std::istreambuf_iterator<char>(f), {});
  }
  ASSERT_NE(text.find("recipe: v2"), std::string::npos);  // the run's config.yaml records its recipe
  std::vector<std::string> authors_ov = ov;
  authors_ov.push_back("dia.recipe=authors");  // as every config.yaml written since the key exists
  const std::string authors_text = config::Config::from_string(small_yaml("dia", dir), authors_ov).dump();
  write_file_atomic_bytes(dir + "/config.yaml", std::vector<uint8_t>(authors_text.begin(), authors_text.end()));
  try {
    Finetuner::resume(dir);
    ADD_FAILURE() << "an authors' run resumed from a DIA_FT4 state";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("dia.recipe: v2"), std::string::npos) << e.what();
  }
}

// v2's switches, and the authors' recipe's own below.
TEST(FinetuneLoop, AblationSwitchesRunAndDiffer) {
  const auto base = run_rows(small_yaml("dia", "ft_run_abl0", "", true), {"train.n_train_itr=2"});
  // The Q target schedule only matters for td0 targets (gae_return's are fixed), so that
  // ablation is run with td0.
  const std::vector<std::vector<std::string>> switches = {
      {"dia.flat_gae=true"}, {"dia.inner_target=gae_return"}, {"dia.inner_deltas=gaussian"},
      {"dia.scale_match=false"}, {"dia.q_target=td0"}, {"dia.q_target=td0", "dia.q_target_update=iteration"},
      {"dia.q_replay_iterations=2"}, {"dia.q_batch_size=32"}, {"env.plant=stiff"}, {"env.timing=post"},
      {"env.collision_check=substep"}, {"train.batch_size_unit=pairs", "train.batch_size=625"}};
  const auto td0 = run_rows(small_yaml("dia", "ft_run_abl_td0", "", true), {"train.n_train_itr=2", "dia.q_target=td0"});
  for (const auto& sw : switches) {
    std::string tag;
    for (const auto& o : sw) tag += o + " ";
    std::vector<std::string> ov = {"train.n_train_itr=2"};
    ov.insert(ov.end(), sw.begin(), sw.end());
    const auto rows = run_rows(small_yaml("dia", "ft_run_abl_" + std::to_string(&sw - switches.data()), "", true), ov);
    ASSERT_EQ(rows.size(), 2u) << tag;
    EXPECT_NE(rows[1], base[1]) << tag;
    if (sw.size() == 2 && sw[0] == "dia.q_target=td0") {
      EXPECT_NE(rows[1], td0[1]) << tag;  // iteration differs from step under td0
    }
  }
}

TEST(FinetuneLoop, AuthorsSwitchesRunAndDiffer) {
  const auto base = run_rows(small_yaml("dia", "ft_run_aabl0"), {"train.n_train_itr=2"});
  const std::vector<std::vector<std::string>> switches = {
      {"dia.inner_deltas=noise"}, {"dia.inner_deltas=gaussian"}, {"dia.scale_match=false"},
      {"dia.q_aggregation=min"}, {"dia.q_scale_reward_factor=0.5"}, {"dia.target_ema_rate=0.5"},
      {"dia.q_minibatch_size=250"}, {"dia.v_inner_minibatch_size=250"},
      {"train.batch_size_unit=samples", "train.batch_size=625"}};
  for (const auto& sw : switches) {
    std::string tag;
    for (const auto& o : sw) tag += o + " ";
    std::vector<std::string> ov = {"train.n_train_itr=2"};
    ov.insert(ov.end(), sw.begin(), sw.end());
    const auto rows = run_rows(small_yaml("dia", "ft_run_aabl_" + std::to_string(&sw - switches.data())), ov);
    ASSERT_EQ(rows.size(), 2u) << tag;
    EXPECT_NE(rows[1], base[1]) << tag;
  }
}

TEST(FinetuneLoop, UnknownKeyIsAnError) {
  EXPECT_THROW(load(small_yaml("dia", "x"), {"train.n_train_itrs=3"}), config::ConfigError);
  EXPECT_THROW(load(small_yaml("dia", "x"), {"dia.inner_target=foo"}), config::ConfigError);
  EXPECT_THROW(load(small_yaml("dia", "x", "", true), {"dia.q_target_update=epoch"}), config::ConfigError);
  EXPECT_THROW(load(small_yaml("dia", "x"), {"env.plant=soft"}), config::ConfigError);
  EXPECT_THROW(load(small_yaml("dia", "x", "", true), {"dia.q_target=td1"}), config::ConfigError);
}

// A key of the other recipe is refused with a message naming the key, the recipe it
// belongs to and where each recipe's keys are listed; so are the v2-only ablations.
TEST(FinetuneLoop, RecipesRefuseEachOthersKeys) {
  auto message = [&](const std::string& yaml, const std::vector<std::string>& ov) -> std::string {
    try {
      load(yaml, ov);
    } catch (const config::ConfigError& e) {
      return e.what();
    }
    return "";
  };
  const std::string a = message(small_yaml("dia", "x"), {"dia.q_batch_size=32"});
  EXPECT_NE(a.find("command line: override 'dia.q_batch_size=32': key 'dia.q_batch_size': belongs to dia.recipe v2"),
            std::string::npos) << a;
  EXPECT_NE(a.find("DIA: the two recipes"), std::string::npos) << a;
  const std::string b = message(small_yaml("dia", "x", "", true), {"dia.critic_q_lr=1e-3"});
  EXPECT_NE(b.find("key 'dia.critic_q_lr': belongs to dia.recipe authors"), std::string::npos) << b;
  const std::string in_file = message(small_yaml("dia", "x", "  q_batch_size: 32\n"), {});
  EXPECT_NE(in_file.find("<config>: key 'dia.q_batch_size': belongs to dia.recipe v2"), std::string::npos) << in_file;
  EXPECT_NE(message(small_yaml("dia", "x"), {"dia.inner_target=gae_return"}).find("v2 ablation"), std::string::npos);
  EXPECT_NE(message(small_yaml("dia", "x", "", true), {"dia.inner_deltas=noise"}).find("authors' ablation"),
            std::string::npos);
  EXPECT_NE(message(small_yaml("dia", "x"), {"dia.critic_q.dropout=0.1"}), "");
  EXPECT_NE(message(small_yaml("dia", "x"), {"act_steps=2"}), "");  // Q sees the whole chunk
  // The authors' defaults where the config is silent.
  const FinetuneConfig f = load(small_yaml("dia", "x", ""), {});
  EXPECT_TRUE(f.authors());
  EXPECT_TRUE(f.pairs());
  EXPECT_EQ(f.q_network.activation_type, Activation::kTanh);
  EXPECT_TRUE(f.q_network.use_layernorm);
  EXPECT_FALSE(f.q_network.residual_style);
  EXPECT_TRUE(f.vk_network.use_layernorm);
  EXPECT_DOUBLE_EQ(f.q_tau, 1.0);
  EXPECT_EQ(f.q_aggregation, QAggregation::kMean);
}

// End to end: the demo config (configs/demo/ft_dia.yaml, the lead's `dia demo`) generates
// M1 demonstrations, pre-trains a small BC policy and fine-tunes it for 25 iterations. The
// final policy's deterministic return must beat the BC policy's (evaluated identically at
// iteration 0) by a margin, and DIA's Q ensemble must track the returns (SPEC 6.1 health).
// The BC policy, and so these numbers, move when the demonstrators or the BC code change;
// the figures this test printed are in docs/FINETUNE.md ("The demo config").
namespace {
struct DemoRun {
  double bc_return = 0, final_return = 0;
  std::vector<double> q_return_corr;  // per iteration
};

// One column of a run's metrics.csv, by name.
std::vector<double> metric_column(const std::string& csv_path, const std::string& name) {
  std::ifstream csv(csv_path);
  std::string line;
  std::getline(csv, line);
  std::vector<std::string> header;
  std::stringstream ss(line);
  for (std::string c; std::getline(ss, c, ',');) header.push_back(c);
  if (std::find(header.begin(), header.end(), name) == header.end())
    throw std::runtime_error("no column " + name + " in " + csv_path);
  std::vector<double> out;
  while (std::getline(csv, line)) out.push_back(metric(metrics_from_csv_row(line, header), name));
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? std::nan("") : (v[(v.size() - 1) / 2] + v[v.size() / 2]) / 2;
}

DemoRun demo_run(const std::string& logdir, const std::vector<std::string>& overrides) {
  namespace fs = std::filesystem;
  fs::remove_all(logdir);
  const std::string src = DIA_SOURCE_DIR;
  FinetuneOptions o;
  o.progress = false;
  o.plot = false;
  std::vector<std::string> ov = {"logdir=" + logdir, "bootstrap.pretrain_config=" + src + "/configs/demo/pretrain.yaml",
                                 "train.val_freq=25"};
  ov.insert(ov.end(), overrides.begin(), overrides.end());
  const std::string dir = run_finetune_from_config(src + "/configs/demo/ft_dia.yaml", ov, o);
  DemoRun r;
  r.bc_return = metric_column(dir + "/metrics.csv", "eval_return").at(0);  // iteration 0 = the BC policy
  r.q_return_corr = metric_column(dir + "/metrics.csv", "q_return_corr");
  std::ifstream fj(dir + "/final_eval.json");
  const std::string j((std::istreambuf_iterator<char>(fj)), std::istreambuf_iterator<char>());
  const auto p = j.find("\"mean_return\": ");
  if (p == std::string::npos) throw std::runtime_error("no mean_return in " + j);
  r.final_return = std::stod(j.substr(p + 15));
  std::printf("%s: BC deterministic return %.3f, after fine-tuning %.3f, median q_return_corr %.3f\n",
              logdir.c_str(), r.bc_return, r.final_return, median(r.q_return_corr));
  return r;
}
}  // namespace

TEST(FinetuneLoop, EndToEndDemoBeatsBc) {
  const DemoRun r = demo_run("ft_run_e2e", {});
  EXPECT_GT(r.final_return, r.bc_return + 10.0);
  // The authors' Q (one-step TD targets, the target heads copied once per iteration) tracks
  // R_t loosely in a 25-iteration run: median corr 0.29 when this test was written. A Q
  // fitted to the wrong actions or next states does not correlate at all.
  EXPECT_GT(median(r.q_return_corr), 0.1);
}

TEST(FinetuneLoop, EndToEndDemoDppoBeatsBc) {
  const DemoRun r = demo_run("ft_run_e2e_dppo", {"method=dppo"});
  // The margin DIA's test uses. This is one seed of a 25-iteration run, so rounding-level
  // changes move it: with Eigen's products it went 4.75 -> 35.35 (609a2c8), with OpenBLAS's
  // 3.61 -> 27.26 (trainer/nn/gemm.h); a run that does not learn stays near the BC's return.
  EXPECT_GT(r.final_return, r.bc_return + 10.0);
  for (double c : r.q_return_corr) EXPECT_TRUE(std::isnan(c));  // DPPO has no Q ensemble
}

// A non-finite advantage stops the run with NonFiniteError and leaves the last good
// checkpoint (pointer, policy and state) exactly as it was.
TEST(FinetuneLoop, NonFiniteStopsAndKeepsLastCheckpoint) {
  namespace fs = std::filesystem;
  fs::remove_all("ft_run_nan");
  {
    const auto yaml = small_yaml("dia", "ft_run_nan");
    auto c = config::Config::from_string(yaml, {"train.n_train_itr=4"});
    Finetuner ft(load_finetune_config(c), fttest::small_avoid_bc(), c.dump());
    FinetuneOptions o;
    o.progress = false;
    o.plot = false;
    o.stop_after = 2;
    ft.run(o);
  }
  auto slurp = [](const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  };
  const std::string policy_before = slurp("ft_run_nan/checkpoint/policy_2.dia");
  const std::string state_before = slurp("ft_run_nan/checkpoint/state_2.bin");
  ASSERT_FALSE(policy_before.empty());
  // Poison the run's config: every nonzero scaled reward overflows to +-Inf from
  // iteration 2 on (the scaler clips to +-10 before the constant applies).
  {
    auto c = config::Config::from_file("ft_run_nan/config.yaml", {"train.reward_scale_const=1e38"});
    std::ofstream f("ft_run_nan/config.yaml");
    f << c.dump();
  }
  auto ft = Finetuner::resume("ft_run_nan");
  FinetuneOptions o;
  o.progress = false;
  o.plot = false;
  EXPECT_THROW(ft->run(o), NonFiniteError);
  EXPECT_EQ(slurp("ft_run_nan/checkpoint/latest"), "2\n");
  EXPECT_EQ(slurp("ft_run_nan/checkpoint/policy_2.dia"), policy_before);
  EXPECT_EQ(slurp("ft_run_nan/checkpoint/state_2.bin"), state_before);
  EXPECT_FALSE(fs::exists("ft_run_nan/checkpoint/policy_3.dia"));
}

// A base policy converted to bf16 (`dia convert --weights bf16`) fine-tunes as the float32
// model with the same (rounded) weights, row for row, and the run writes float32
// checkpoints that load (the trainer's updates make the weights non-bf16 at once).
TEST(FinetuneLoop, Bf16BasePolicyTrainsAsItsFloat32Values) {
  PolicyModel bf16 = fttest::small_avoid_bc();
  std::string err;
  ASSERT_TRUE(checkpoint::convert_to_bf16(&bf16, &err)) << err;
  ASSERT_TRUE(checkpoint::actor_weights_bf16(bf16));
  PolicyModel widened = bf16;
  checkpoint::convert_to_fp32(&widened);
  ASSERT_FALSE(checkpoint::actor_weights_bf16(widened));
  const std::string dir = (std::filesystem::temp_directory_path() / "dia_ft_bf16_base").string();
  const std::string yaml = small_yaml("dppo", dir);
  const std::vector<std::string> ov = {"train.n_train_itr=1", "train.save_model_freq=1"};
  std::vector<std::string> rows[2];
  for (int i = 0; i < 2; ++i) {
    std::filesystem::remove_all(dir);
    Finetuner ft(load(yaml, ov), i == 0 ? bf16 : widened, yaml);
    FinetuneOptions o;
    o.progress = false;
    o.plot = false;
    ft.run(o);
    for (const auto& m : ft.metrics()) rows[i].push_back(m.json_without_times());
  }
  ASSERT_EQ(rows[0].size(), 1u);
  EXPECT_EQ(rows[0], rows[1]);
  PolicyModel saved;
  ASSERT_TRUE(checkpoint::read_file(dir + "/checkpoint/policy_1.dia", &saved, &err)) << err;
  EXPECT_FALSE(checkpoint::actor_weights_bf16(saved));
  std::filesystem::remove_all(dir);
}
