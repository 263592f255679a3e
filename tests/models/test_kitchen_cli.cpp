// `dia demos --task kitchen --variant ...` end to end: the HDF5 it writes holds exactly what
// the demonstrators make (through the trainer's reader), names the variant's env and
// targets, and bad arguments write nothing.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <map>
#include <string>

#include "models/kitchen/kitchen_demos.h"
#include "models/kitchen/kitchen_env.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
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

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

bool is_png(const std::string& path) {
  const std::string s = slurp(path);
  return s.size() > 5000 && s.compare(1, 3, "PNG") == 0;
}

}  // namespace

TEST(KitchenCli, DemosRoundTrip) {
  for (const char* v : {"complete", "mixed"}) {
    const std::string out = tmp_path(std::string(v) + ".hdf5"), log = tmp_path("log.txt");
    ASSERT_EQ(run(std::string("demos --task kitchen --variant ") + v +
                      " --episodes 3 --seed 4 --out " + out,
                  log),
              0);
    const data::DemoSet set = data::read_robomimic_hdf5(out, {"state"});
    const auto demos = models::kitchen::make_demos(v, 3, 4);
    EXPECT_EQ(set.action_dim, 4);
    EXPECT_EQ(set.env_name, models::kitchen::variant_by_name(v).task);
    EXPECT_NE(set.env_args.find("\"robot\": \"gripper\""), std::string::npos) << set.env_args;
    EXPECT_NE(set.env_args.find(std::string("\"variant\": \"") + v + "\""), std::string::npos)
        << set.env_args;
    EXPECT_NE(
        set.env_args.find(std::string(v) == "mixed" ? "\"bottom burner\"" : "\"slide cabinet\""),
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

// `dia plot-flow`: from a dataset, the replayed completion orders are the demonstrators'
// own (printed per position); from a random-weight checkpoint, rollouts run to the end.
TEST(KitchenCli, PlotFlowFromDatasetAndCheckpoint) {
  const std::string data = tmp_path("flow.hdf5"), png = tmp_path("flow.png"),
                    log = tmp_path("flow.txt");
  ASSERT_EQ(run("demos --task kitchen --variant partial --episodes 5 --seed 2 --out " + data), 0);
  ASSERT_EQ(run("plot-flow --dataset " + data + " --out " + png, log), 0);
  EXPECT_TRUE(is_png(png));
  const std::string text = slurp(log);
  // The first position's counts are those of the demonstrations' first subtasks.
  std::map<std::string, int> first;
  int targets = 0;
  for (const auto& d : models::kitchen::make_demos("partial", 5, 2)) {
    ++first[models::kitchen::element_labels()[static_cast<std::size_t>(d.subtasks.at(0))]];
    targets += d.targets_completed;
  }
  std::string expected = "  position 1:";
  for (int e = 0; e < models::kitchen::kNumElements; ++e) {
    const auto& l = models::kitchen::element_labels()[static_cast<std::size_t>(e)];
    if (first.count(l)) expected += " " + l + " " + std::to_string(first[l]) + ",";
  }
  EXPECT_NE(text.find(expected), std::string::npos) << expected << "\n" << text;
  char mean[64];
  std::snprintf(mean, sizeof mean, "completed: %.3f per episode", targets / 5.0);
  EXPECT_NE(text.find(mean), std::string::npos) << text;

  auto spec = *checkpoint::preset_spec("tiny");
  spec.obs_dim = models::kitchen::kObsDim;
  spec.action_dim = models::kitchen::kActionDim;
  spec.horizon_steps = 4;
  spec.act_steps = 4;
  spec.obs_min = -1.f;
  spec.obs_max = 1.5f;
  spec.action_min = -1.f;
  spec.action_max = 1.f;
  const std::string ckpt = tmp_path("kitchen.dia"), png2 = tmp_path("flow2.png");
  checkpoint::write_file_atomic(ckpt, checkpoint::make_random_model(spec, 1));
  ASSERT_EQ(
      run("plot-flow --checkpoint " + ckpt + " --task kitchen_mixed --episodes 3 --out " + png2,
          log),
      0);
  EXPECT_TRUE(is_png(png2));
  EXPECT_NE(slurp(log).find("kitchen_mixed, 3 episodes"), std::string::npos) << slurp(log);
  // Bad input: both sources, another task's dataset width, an unknown task.
  EXPECT_NE(run("plot-flow --dataset " + data + " --checkpoint " + ckpt + " --out " + png2 +
                " 2>/dev/null"),
            0);
  EXPECT_NE(run("plot-flow --checkpoint " + ckpt + " --task lift --out " + png2 + " 2>/dev/null"),
            0);
  for (const auto& f : {data, png, log, ckpt, png2}) std::remove(f.c_str());
}

// `dia eval --flow-png` (issue 14 item 3): the same flow from dia eval's own episodes, with
// eval's summary (success = full-task success on Kitchen); bad input fails before any
// rollout and writes nothing.
TEST(KitchenCli, EvalDrawsTheFlowOfItsEpisodes) {
  auto spec = *checkpoint::preset_spec("tiny");
  spec.obs_dim = models::kitchen::kObsDim;
  spec.action_dim = models::kitchen::kActionDim;
  spec.horizon_steps = 4;
  spec.act_steps = 4;
  const std::string ckpt = tmp_path("eval_flow.dia"), png = tmp_path("eval_flow.png"),
                    log = tmp_path("eval_flow.txt");
  checkpoint::write_file_atomic(ckpt, checkpoint::make_random_model(spec, 3));
  ASSERT_EQ(run("eval --checkpoint " + ckpt + " --task kitchen --robot gripper --episodes 3 --flow-png " + png, log), 0);
  EXPECT_TRUE(is_png(png));
  const std::string text = slurp(log);
  EXPECT_NE(text.find("episodes 3 | return"), std::string::npos) << text;
  EXPECT_NE(text.find("subtask-completion flow: kitchen, 3 episodes"), std::string::npos) << text;
  EXPECT_NE(text.find("  position 1:"), std::string::npos) << text;
  std::remove(png.c_str());
  // Not Kitchen, or an unwritable path: an error, and no PNG.
  EXPECT_NE(run("eval --checkpoint " + ckpt + " --task lift --episodes 1 --flow-png " + png + " 2>/dev/null"), 0);
  // (Under a regular file: a missing directory is created, docs/RELIABILITY.md "Output paths".)
  EXPECT_NE(run("eval --checkpoint " + ckpt + " --task kitchen --robot gripper --episodes 1 --flow-png " + ckpt + "/f.png 2>/dev/null"), 0);
  EXPECT_NE(access(png.c_str(), F_OK), 0);
  for (const auto& f : {ckpt, log}) std::remove(f.c_str());
}
