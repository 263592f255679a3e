// The command line of issue 4 end to end: `dia demos` writes what the demonstrators make
// (HDF5 round trip through the trainer's reader), `dia plot-paths` draws PNGs from a
// dataset and from a checkpoint's rollouts.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

#include "models/avoid/avoid_demos.h"
#include "models/lift/lift_demos.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"
#include "trainer/dataset/robomimic_hdf5.h"

using namespace dia;

namespace {

std::string tmp_path(const std::string& name) {
  return "/tmp/dia_models_cli_" + std::to_string(getpid()) + "_" + name;
}

int run(const std::string& args) {
  const std::string cmd = std::string(DIA_BIN) + " " + args + " > /dev/null";
  return std::system(cmd.c_str());
}

bool is_png(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  char magic[8] = {0};
  f.read(magic, 8);
  f.seekg(0, std::ios::end);
  return f.good() && std::string(magic + 1, 3) == "PNG" && f.tellg() > 5000;
}

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

void expect_same(const std::vector<models::Demo>& demos, const data::DemoSet& set) {
  ASSERT_EQ(set.episodes.size(), demos.size());
  for (std::size_t i = 0; i < demos.size(); ++i) {
    const auto& d = demos[i];
    const auto& e = set.episodes[i];
    ASSERT_EQ(e.num_samples, d.num_steps);
    EXPECT_EQ(e.obs_width.at("state"), d.obs_dim);
    EXPECT_EQ(e.obs.at("state"), d.obs);  // bit for bit
    EXPECT_EQ(e.actions, d.actions);
    EXPECT_EQ(e.rewards, d.rewards);
    ASSERT_EQ(e.dones.size(), static_cast<std::size_t>(d.num_steps));
    EXPECT_EQ(e.dones.back(), 1);
    EXPECT_EQ(e.dones.front(), d.num_steps == 1 ? 1 : 0);
  }
}

}  // namespace

TEST(Cli, DemosAvoidRoundTrip) {
  const std::string out = tmp_path("m2.hdf5");
  ASSERT_EQ(run("demos --task avoid --variant m2 --episodes 6 --seed 5 --out " + out), 0);
  const data::DemoSet set = data::read_robomimic_hdf5(out, {"state"});
  EXPECT_EQ(set.action_dim, 2);
  EXPECT_NE(set.env_args.find("\"m2\""), std::string::npos);
  expect_same(models::avoid::make_demos("m2", 6, 5), set);

  const std::string png = tmp_path("m2.png");
  ASSERT_EQ(run("plot-paths --dataset " + out + " --out " + png), 0);
  EXPECT_TRUE(is_png(png));
  std::remove(out.c_str());
  std::remove(png.c_str());
}

TEST(Cli, DemosLiftRoundTrip) {
  const std::string out = tmp_path("lift.hdf5");
  ASSERT_EQ(run("demos --task lift --episodes 6 --seed 2 --out " + out), 0);
  const data::DemoSet set = data::read_robomimic_hdf5(out, {"state"});
  EXPECT_EQ(set.action_dim, 7);
  expect_same(models::lift::make_demos(6, 2), set);
  std::remove(out.c_str());
}

TEST(Cli, DemosRejectsBadArguments) {
  const std::string out = tmp_path("bad.hdf5");
  EXPECT_NE(run("demos --task avoid --variant m9 --out " + out + " 2>/dev/null"), 0);
  EXPECT_NE(run("demos --task avoid --out " + out + " 2>/dev/null"), 0);
  EXPECT_NE(run("demos --task push --out " + out + " 2>/dev/null"), 0);
  EXPECT_NE(access(out.c_str(), F_OK), 0);  // nothing written
}

TEST(Cli, PlotPathsFromCheckpointRollouts) {
  // A random-weight Avoid policy whose actions map to +-2 cm deltas.
  auto spec = *checkpoint::preset_spec("tiny");
  spec.obs_dim = 4;
  spec.action_dim = 2;
  spec.horizon_steps = 4;
  spec.act_steps = 4;
  spec.obs_min = -0.3f;
  spec.obs_max = 0.8f;
  spec.action_min = -0.02f;
  spec.action_max = 0.02f;
  const std::string ckpt = tmp_path("avoid.dia");
  checkpoint::write_file_atomic(ckpt, checkpoint::make_random_model(spec, 1));
  const std::string png = tmp_path("rollouts.png");
  ASSERT_EQ(run("plot-paths --checkpoint " + ckpt + " --episodes 8 --seed 3 --out " + png), 0);
  EXPECT_TRUE(is_png(png));
  EXPECT_NE(run("plot-paths --out " + png + " 2>/dev/null"), 0);  // no source given
  // Coloured along the episode (the paper's path figure): a PNG, and a different one.
  const std::string by_time = tmp_path("rollouts_time.png");
  ASSERT_EQ(run("plot-paths --checkpoint " + ckpt + " --episodes 8 --seed 3 --color-by time --out " + by_time), 0);
  EXPECT_TRUE(is_png(by_time));
  EXPECT_NE(slurp(by_time), slurp(png));
  std::remove(by_time.c_str());
  EXPECT_NE(run("plot-paths --checkpoint " + ckpt + " --color-by route --out " + by_time + " 2>/dev/null"), 0);
  EXPECT_NE(access(by_time.c_str(), F_OK), 0);  // a bad --color-by writes nothing
  std::remove(ckpt.c_str());
  std::remove(png.c_str());
}
