// `dia import-d3il` end to end: D3IL-format pickles (written by the system python from
// trajectories defined here) become robomimic HDF5 with DPPO's observations and actions,
// filtered per variant; bad files fail with the file's name and write nothing.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "trainer/dataset/robomimic_hdf5.h"

namespace fs = std::filesystem;
using namespace dia;

namespace {

struct Rec {
  double dx, dy, cx, cy;
};

// A desired path climbing 0.0125 per record through row 1 at x1, row 2 at x2 and row 3
// at x3; the measured position trails it by one record.
std::vector<Rec> episode(double x1, double x2, double x3, int extra = 0) {
  const double ky[5] = {-0.28, -0.1, 0.08, 0.26, 0.45};
  const double kx[5] = {0.525, x1, x2, x3, x3};
  std::vector<Rec> r;
  for (double y = -0.28; y < 0.45 + extra * 0.0125; y += 0.0125) {
    int i = 0;
    while (i < 3 && y > ky[i + 1]) ++i;
    const double w = std::min(1.0, (y - ky[i]) / (ky[i + 1] - ky[i]));
    const double x = kx[i] + (kx[i + 1] - kx[i]) * w;
    const double px = r.empty() ? x : r.back().dx, py = r.empty() ? y : r.back().dy;
    r.push_back({x, y, px, py});
  }
  return r;
}

void write_txt(const fs::path& dir, const std::string& name, const std::vector<Rec>& e) {
  std::FILE* f = std::fopen((dir / (name + ".txt")).c_str(), "w");
  ASSERT_NE(f, nullptr);
  for (const Rec& r : e)
    std::fprintf(f, "%.17g %.17g 0.12 %.17g %.17g 0.12\n", r.dx, r.dy, r.cx, r.cy);
  std::fclose(f);
}

int run(const std::string& args, const fs::path& log) {
  const std::string cmd = std::string(DIA_BIN) + " " + args + " > " + log.string() + " 2>&1";
  return std::system(cmd.c_str());
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

class ImportD3il : public ::testing::Test {
 protected:
  void SetUp() override {
    root = fs::temp_directory_path() / ("dia_import_d3il_" + std::to_string(getpid()));
    fs::remove_all(root);
    fs::create_directories(root / "txt");
    eps["ep_125"] = episode(0.6, 0.3, 0.28);
    eps["ep_126"] = episode(0.6, 0.3, 0.42, 3);
    eps["ep_127"] = episode(0.6, 0.3, 0.58);
    eps["ep_025"] = episode(0.4, 0.3, 0.28);  // left of row 1: misses required mode 1
    for (auto& [n, e] : eps) write_txt(root / "txt", n, e);
    make_pickles(root / "txt", root / "pkl");
  }
  void TearDown() override { fs::remove_all(root); }
  void make_pickles(const fs::path& src, const fs::path& dst) {
    const std::string cmd = std::string(DIA_TEST_PYTHON) + " " + DIA_SOURCE_DIR +
                            "/tests/models/d3il/make_pickles.py " + src.string() + " " +
                            dst.string();
    ASSERT_EQ(std::system(cmd.c_str()), 0);
  }
  // DPPO's rule on the records defined here: obs[t] = (des[t], c[t]), action[t] =
  // des[t+1] - des[t] in double, each stored as float32; T records give T-1 steps.
  void expect_episode(const data::DemoEpisode& ep, const std::vector<Rec>& e) {
    ASSERT_EQ(ep.num_samples, static_cast<int>(e.size()) - 1);
    const auto& obs = ep.obs.at("state");
    for (int t = 0; t < ep.num_samples; ++t) {
      const Rec& r = e[static_cast<std::size_t>(t)];
      const Rec& n = e[static_cast<std::size_t>(t) + 1];
      ASSERT_EQ(obs[4 * t + 0], static_cast<float>(r.dx)) << t;
      ASSERT_EQ(obs[4 * t + 1], static_cast<float>(r.dy)) << t;
      ASSERT_EQ(obs[4 * t + 2], static_cast<float>(r.cx)) << t;
      ASSERT_EQ(obs[4 * t + 3], static_cast<float>(r.cy)) << t;
      ASSERT_EQ(ep.actions[2 * t + 0], static_cast<float>(n.dx - r.dx)) << t;
      ASSERT_EQ(ep.actions[2 * t + 1], static_cast<float>(n.dy - r.dy)) << t;
    }
    EXPECT_EQ(ep.dones.back(), 1);
  }
  fs::path root;
  std::map<std::string, std::vector<Rec>> eps;
};

}  // namespace

TEST_F(ImportD3il, NoFilterKeepsEveryEpisodeInNameOrder) {
  const fs::path out = root / "all.hdf5";
  ASSERT_EQ(run("import-d3il " + (root / "pkl").string() + " --out " + out.string(), root / "log"),
            0)
      << slurp(root / "log");
  const auto set = data::read_robomimic_hdf5(out.string());
  ASSERT_EQ(set.episodes.size(), 4u);
  int i = 0;
  for (const auto& [name, e] : eps) expect_episode(set.episodes[static_cast<std::size_t>(i++)], e);
  EXPECT_NE(set.env_args.find("\"source\": \"d3il\""), std::string::npos);
}

TEST_F(ImportD3il, VariantFiltersLikeDppo) {
  const std::map<std::string, std::vector<std::string>> kept = {
      {"m1", {"ep_125", "ep_126"}}, {"m2", {"ep_125", "ep_127"}}, {"m3", {"ep_125"}}};
  for (const auto& [variant, names] : kept) {
    const fs::path out = root / (variant + ".hdf5");
    ASSERT_EQ(run("import-d3il " + (root / "pkl").string() + " --variant " + variant + " --out " +
                      out.string(),
                  root / "log"),
              0)
        << slurp(root / "log");
    const auto set = data::read_robomimic_hdf5(out.string());
    ASSERT_EQ(set.episodes.size(), names.size()) << variant;
    for (std::size_t k = 0; k < names.size(); ++k) expect_episode(set.episodes[k], eps[names[k]]);
    const std::string log = slurp(root / "log");
    EXPECT_NE(log.find("dropped ep_025.pkl misses required mode 1"), std::string::npos) << log;
  }
}

TEST_F(ImportD3il, BadInputNamesTheFileAndWritesNothing) {
  const fs::path out = root / "bad.hdf5";
  // A pickle without robot.c_pos.
  fs::create_directories(root / "txt_bad");
  write_txt(root / "txt_bad", "bad_missing_c_pos", eps["ep_125"]);
  make_pickles(root / "txt_bad", root / "pkl_bad");
  EXPECT_NE(
      run("import-d3il " + (root / "pkl_bad").string() + " --out " + out.string(), root / "log"),
      0);
  EXPECT_NE(slurp(root / "log").find("bad_missing_c_pos.pkl: robot.c_pos missing"),
            std::string::npos)
      << slurp(root / "log");
  EXPECT_FALSE(fs::exists(out));
  // Not a pickle at all.
  fs::remove_all(root / "pkl_bad");
  fs::create_directories(root / "pkl_bad");
  std::ofstream(root / "pkl_bad" / "junk.pkl") << "not a pickle";
  EXPECT_NE(
      run("import-d3il " + (root / "pkl_bad").string() + " --out " + out.string(), root / "log"),
      0);
  EXPECT_NE(slurp(root / "log").find("junk.pkl: not a readable pickle"), std::string::npos)
      << slurp(root / "log");
  EXPECT_FALSE(fs::exists(out));
  // No python to run the reader; a missing directory; an unknown variant.
  EXPECT_NE(run("import-d3il " + (root / "pkl").string() + " --variant m3 --out " + out.string() +
                    " --python /nonexistent/python3",
                root / "log"),
            0);
  EXPECT_NE(run("import-d3il " + (root / "nope").string() + " --out " + out.string(), root / "log"),
            0);
  EXPECT_NE(slurp(root / "log").find("not a directory"), std::string::npos);
  EXPECT_NE(run("import-d3il " + (root / "pkl").string() + " --variant m4 --out " + out.string(),
                root / "log"),
            0);
  EXPECT_NE(slurp(root / "log").find("unknown --variant 'm4'"), std::string::npos);
  EXPECT_FALSE(fs::exists(out));
  // An existing output is left intact by a failed import.
  std::ofstream(out) << "keep me";
  EXPECT_NE(
      run("import-d3il " + (root / "pkl_bad").string() + " --out " + out.string(), root / "log"),
      0);
  EXPECT_EQ(slurp(out), "keep me");
}
