// `dia demos --task kitchen --variant ...` end to end: the HDF5 it writes holds exactly what
// the demonstrators make (through the trainer's reader), names the variant's env and
// targets, and bad arguments write nothing.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "models/kitchen/kitchen_demos.h"
#include "trainer/dataset/robomimic_hdf5.h"

using namespace dia;

namespace {

std::string tmp_path(const std::string& name) {
  return "/tmp/dia_kitchen_cli_" + std::to_string(getpid()) + "_" + name;
}

int run(const std::string& args, const std::string& stdout_to = "/dev/null") {
  const std::string cmd = std::string(DIA_BIN) + " " + args + " > " + stdout_to;
  return std::system(cmd.c_str());
}

}  // namespace

TEST(KitchenCli, DemosRoundTrip) {
  for (const char* v : {"complete", "mixed"}) {
    const std::string out = tmp_path(std::string(v) + ".hdf5"), log = tmp_path("log.txt");
    ASSERT_EQ(run(std::string("demos --task kitchen --variant ") + v + " --episodes 3 --seed 4 --out " + out, log), 0);
    const data::DemoSet set = data::read_robomimic_hdf5(out, {"state"});
    const auto demos = models::kitchen::make_demos(v, 3, 4);
    EXPECT_EQ(set.action_dim, 4);
    EXPECT_EQ(set.env_name, models::kitchen::variant_by_name(v).task);
    EXPECT_NE(set.env_args.find(std::string("\"variant\": \"") + v + "\""), std::string::npos) << set.env_args;
    EXPECT_NE(set.env_args.find(std::string(v) == "mixed" ? "\"bottom burner\"" : "\"slide cabinet\""),
              std::string::npos)
        << set.env_args;
    ASSERT_EQ(set.episodes.size(), demos.size());
    for (std::size_t i = 0; i < demos.size(); ++i) {
      const auto& e = set.episodes[i];
      ASSERT_EQ(e.num_samples, demos[i].num_steps);
      EXPECT_EQ(e.obs_width.at("state"), 29);
      EXPECT_EQ(e.obs.at("state"), demos[i].obs);  // bit for bit
      EXPECT_EQ(e.actions, demos[i].actions);
      EXPECT_EQ(e.rewards, demos[i].rewards);
      EXPECT_EQ(e.dones.back(), 1);
    }
    // The summary states the sets' statistics.
    FILE* f = std::fopen(log.c_str(), "r");
    ASSERT_NE(f, nullptr);
    std::string text;
    char buf[512];
    while (std::fgets(buf, sizeof buf, f)) text += buf;
    std::fclose(f);
    EXPECT_NE(text.find("target subtasks completed per demo"), std::string::npos) << text;
    if (std::string(v) == "complete") {
      EXPECT_NE(text.find("4: 3,"), std::string::npos) << text;
    }
    std::remove(out.c_str());
    std::remove(log.c_str());
  }
}

TEST(KitchenCli, DemosRejectsBadArguments) {
  const std::string out = tmp_path("bad.hdf5");
  EXPECT_NE(run("demos --task kitchen --out " + out + " 2>/dev/null"), 0);  // no variant
  EXPECT_NE(run("demos --task kitchen --variant full --out " + out + " 2>/dev/null"), 0);
  EXPECT_NE(access(out.c_str(), F_OK), 0);  // nothing written
}
