// The metrics table (trainer/finetune/metrics.h): the one list that writes metrics.csv,
// metrics.jsonl and the trainer state's rows, and reads a metric by name.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "trainer/finetune/metrics.h"

using namespace dia::finetune;

namespace {
IterationMetrics sample() {
  IterationMetrics m;
  m.itr = 7;
  m.env_steps = 123456789012LL;  // beyond int, printed in full
  m.train_return = 1.0 / 3;
  m.train_episodes = 12;
  m.eval_return = std::numeric_limits<double>::quiet_NaN();
  m.pg_loss = -std::numeric_limits<double>::infinity();
  m.minibatches = 40;
  m.critic_lr = 1e-3;
  m.t_total = 2.5;
  return m;
}
}  // namespace

// The header of every metrics.csv written so far: scripts and plots depend on it.
TEST(Metrics, HeaderIsTheTableInOrder) {
  EXPECT_EQ(IterationMetrics::csv_header(),
            "itr,env_steps,train_return,train_success,train_time_to_success,train_episodes,"
            "eval_return,eval_success,approx_kl,clipfrac,ratio,pg_loss,v_loss,explained_variance,"
            "adv_out_std,adv_in_std,c_b,adv_in_out_corr,q_return_corr,q_sd_ratio,q_loss,vk_loss,minibatches,"
            "actor_lr,critic_lr,t_rollout,t_advantage,t_update,t_critics,t_eval,t_total");
  ASSERT_EQ(metric_columns().size(), 31u);
  EXPECT_EQ(metric_names_without_times().size(), 25u);
  // The wall times come last, so json_without_times() is a prefix of json().
  for (size_t i = 0; i < metric_columns().size(); ++i)
    EXPECT_EQ(metric_columns()[i].wall_time, i >= 25) << metric_columns()[i].name;
}

TEST(Metrics, CsvAndJsonFormatEachKind) {
  const auto m = sample();
  EXPECT_EQ(m.csv_row(),
            "7,123456789012,0.333333333,0,0,12,NaN,0,0,0,0,-Infinity,0,0,0,0,0,0,0,0,0,0,40,0,0.001,0,0,0,0,0,2.5");
  const std::string j = m.json();
  EXPECT_EQ(j.rfind("{\"itr\":7,\"env_steps\":123456789012,\"train_return\":0.333333333,", 0), 0u) << j;
  EXPECT_NE(j.find("\"eval_return\":null,"), std::string::npos) << j;
  EXPECT_NE(j.find("\"pg_loss\":null,"), std::string::npos) << j;
  EXPECT_NE(j.find("\"minibatches\":40,"), std::string::npos) << j;
  EXPECT_NE(j.find(",\"t_total\":2.5}"), std::string::npos) << j;
  EXPECT_EQ(j.back(), '}');
  const std::string jt = m.json_without_times();
  EXPECT_EQ(j.compare(0, jt.size(), jt), 0);
  EXPECT_EQ(jt.find("t_total"), std::string::npos);
  const std::string tail = ",\"critic_lr\":0.001";  // unclosed, as it always was
  EXPECT_EQ(jt.compare(jt.size() - tail.size(), tail.size(), tail), 0) << jt;
}

TEST(Metrics, LookupByName) {
  auto m = sample();
  EXPECT_EQ(metric(m, "itr"), 7);
  EXPECT_EQ(metric(m, "env_steps"), 123456789012.0);
  EXPECT_EQ(metric(m, "train_return"), 1.0 / 3);
  EXPECT_TRUE(std::isnan(metric(m, "eval_return")));
  set_metric(m, "minibatches", 3);
  EXPECT_EQ(m.minibatches, 3);
  set_metric(m, "q_loss", 0.25);
  EXPECT_EQ(m.q_loss, 0.25);
  ASSERT_NE(find_metric("c_b"), nullptr);
  EXPECT_EQ(find_metric("nope"), nullptr);
  try {
    metric(m, "adv_std");
    ADD_FAILURE() << "an unknown metric was read";
  } catch (const std::out_of_range& e) {
    EXPECT_NE(std::string(e.what()).find("'adv_std'"), std::string::npos) << e.what();
  }
}

// A CSV row reads back into the same row (9 digits: a second round trip is exact).
TEST(Metrics, CsvRowReadsBackByHeader) {
  const auto m = sample();
  std::vector<std::string> header;
  for (const auto& c : metric_columns()) header.push_back(c.name);
  const auto back = metrics_from_csv_row(m.csv_row(), header);
  EXPECT_EQ(back.csv_row(), m.csv_row());
  EXPECT_EQ(back.env_steps, m.env_steps);
  EXPECT_TRUE(std::isinf(back.pg_loss) && back.pg_loss < 0);
  EXPECT_TRUE(std::isnan(back.eval_return));
  // Cells land by name, whatever the order.
  const auto two = metrics_from_csv_row("0.5,9", {"c_b", "itr"});
  EXPECT_EQ(two.c_b, 0.5);
  EXPECT_EQ(two.itr, 9);
  auto error_of = [](const std::string& row, const std::vector<std::string>& h) {
    try {
      metrics_from_csv_row(row, h);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error_of("1,2", {"itr"}).find("2 cells, its header 1"), std::string::npos);
  EXPECT_NE(error_of("1", {"bogus"}).find("unknown column 'bogus'"), std::string::npos);
  EXPECT_NE(error_of("1x", {"itr"}).find("column itr: not a number: '1x'"), std::string::npos);
}
