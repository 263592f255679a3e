// robomimic HDF5 writer/reader round trip, every malformed-file kind, normalisation and
// DPPO's chunk windows.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "trainer/dataset/robomimic_hdf5.h"
#include "trainer/dataset/sequence.h"

namespace dia::test {
namespace {

using data::DemoEpisode;
using data::DemoSet;

std::string tmp_path(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("dia_test_dataset_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

// Episode e has length len; obs "pos" (width 2) = (10 e + s, -s), "vel" (width 1) = s;
// actions (width 2) = (s, 100 e).
DemoSet make_set(const std::vector<int>& lengths) {
  DemoSet set;
  set.env_name = "toy";
  set.env_args = R"({"env_name": "toy"})";
  set.action_dim = 2;
  for (size_t e = 0; e < lengths.size(); ++e) {
    DemoEpisode ep;
    ep.num_samples = lengths[e];
    ep.obs_width["pos"] = 2;
    ep.obs_width["vel"] = 1;
    for (int s = 0; s < lengths[e]; ++s) {
      ep.obs["pos"].push_back(10.0f * e + s);
      ep.obs["pos"].push_back(-static_cast<float>(s));
      ep.obs["vel"].push_back(static_cast<float>(s));
      ep.actions.push_back(static_cast<float>(s));
      ep.actions.push_back(100.0f * e);
      ep.rewards.push_back(0.5f * s);
      ep.dones.push_back(s + 1 == lengths[e]);
    }
    set.episodes.push_back(ep);
  }
  return set;
}

template <class F>
std::string error_of(F f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(Dataset, WriteReadRoundTrip) {
  const std::string path = tmp_path("roundtrip.hdf5");
  const DemoSet set = make_set({5, 3, 12});
  data::write_robomimic_hdf5(path, set);
  // No temporary of the atomic write (runtime/io: "<name>.tmp.XXXXXX") is left beside it.
  for (const auto& e : std::filesystem::directory_iterator(std::filesystem::path(path).parent_path()))
    EXPECT_NE(e.path().filename().string().rfind(std::filesystem::path(path).filename().string() + ".tmp", 0), 0u)
        << e.path();
  const DemoSet r = data::read_robomimic_hdf5(path);
  EXPECT_EQ(r.env_name, "toy");
  EXPECT_EQ(r.env_args, set.env_args);
  EXPECT_EQ(r.action_dim, 2);
  ASSERT_EQ(r.episodes.size(), 3u);
  for (size_t e = 0; e < 3; ++e) {
    EXPECT_EQ(r.episodes[e].num_samples, set.episodes[e].num_samples);
    EXPECT_EQ(r.episodes[e].obs, set.episodes[e].obs);
    EXPECT_EQ(r.episodes[e].obs_width, set.episodes[e].obs_width);
    EXPECT_EQ(r.episodes[e].actions, set.episodes[e].actions);
    EXPECT_EQ(r.episodes[e].rewards, set.episodes[e].rewards);
    EXPECT_EQ(r.episodes[e].dones, set.episodes[e].dones);
  }
  // Chosen keys only.
  const DemoSet k = data::read_robomimic_hdf5(path, {"vel"});
  EXPECT_EQ(k.episodes[0].obs.size(), 1u);
  EXPECT_NE(error_of([&] { data::read_robomimic_hdf5(path, {"nope"}); }).find("demo_0/obs/nope: missing"),
            std::string::npos);
}

TEST(Dataset, WriterCreatesMissingParentDirectories) {
  const std::filesystem::path dir = std::filesystem::path(tmp_path("fresh_dir")) / "a" / "b";
  std::filesystem::remove_all(dir.parent_path());
  const std::string path = (dir / "demos.hdf5").string();
  data::write_robomimic_hdf5(path, make_set({4, 6}));
  EXPECT_EQ(data::read_robomimic_hdf5(path).episodes.size(), 2u);
}

TEST(Dataset, DemoOrderIsNumeric) {
  const std::string path = tmp_path("order.hdf5");
  std::vector<int> lens(12);
  for (int i = 0; i < 12; ++i) lens[i] = i + 1;
  data::write_robomimic_hdf5(path, make_set(lens));
  const DemoSet r = data::read_robomimic_hdf5(path);
  for (int i = 0; i < 12; ++i) EXPECT_EQ(r.episodes[i].num_samples, i + 1);  // demo_10 after demo_9
}

// Helpers that corrupt a valid file in one specific way with the HDF5 C API.
void with_file(const std::string& path, const std::function<void(hid_t)>& f) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  f(file);
  H5Fclose(file);
}

void replace_dataset(hid_t file, const std::string& name, hid_t type, std::vector<hsize_t> dims,
                     const void* data, hid_t mem_type) {
  H5Ldelete(file, name.c_str(), H5P_DEFAULT);
  const hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
  const hid_t ds = H5Dcreate2(file, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Dwrite(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
  H5Dclose(ds);
  H5Sclose(space);
}

std::string corrupt_and_read(const std::string& name, const std::function<void(hid_t)>& f) {
  const std::string path = tmp_path(name + ".hdf5");
  data::write_robomimic_hdf5(path, make_set({4, 6}));
  with_file(path, f);
  return error_of([&] { data::read_robomimic_hdf5(path); });
}

TEST(Dataset, MalformedFilesNameDemoAndField) {
  std::string e;
  e = corrupt_and_read("nodata", [](hid_t f) { H5Ldelete(f, "data", H5P_DEFAULT); });
  EXPECT_NE(e.find("missing group /data"), std::string::npos) << e;

  e = corrupt_and_read("noobs", [](hid_t f) { H5Ldelete(f, "data/demo_1/obs", H5P_DEFAULT); });
  EXPECT_NE(e.find("/data/demo_1/obs: missing group"), std::string::npos) << e;

  e = corrupt_and_read("noactions", [](hid_t f) { H5Ldelete(f, "data/demo_0/actions", H5P_DEFAULT); });
  EXPECT_NE(e.find("/data/demo_0/actions: missing"), std::string::npos) << e;

  e = corrupt_and_read("ragged", [](hid_t f) {
    std::vector<float> v(5 * 2, 1.0f);
    replace_dataset(f, "data/demo_1/obs/pos", H5T_IEEE_F32LE, {5, 2}, v.data(), H5T_NATIVE_FLOAT);
  });
  EXPECT_NE(e.find("/data/demo_1/obs/pos"), std::string::npos) << e;
  EXPECT_NE(e.find("ragged"), std::string::npos) << e;

  e = corrupt_and_read("dtype", [](hid_t f) {
    std::vector<double> v(4 * 2, 1.0);
    replace_dataset(f, "data/demo_0/obs/pos", H5T_IEEE_F64LE, {4, 2}, v.data(), H5T_NATIVE_DOUBLE);
  });
  EXPECT_NE(e.find("/data/demo_0/obs/pos: expected dtype float32, got float64"), std::string::npos) << e;

  e = corrupt_and_read("intactions", [](hid_t f) {
    std::vector<int> v(6 * 2, 1);
    replace_dataset(f, "data/demo_1/actions", H5T_STD_I32LE, {6, 2}, v.data(), H5T_NATIVE_INT);
  });
  EXPECT_NE(e.find("/data/demo_1/actions: expected dtype float32, got int32"), std::string::npos) << e;

  e = corrupt_and_read("nan", [](hid_t f) {
    std::vector<float> v(6 * 2, 0.0f);
    v[7] = std::nanf("");
    replace_dataset(f, "data/demo_1/actions", H5T_IEEE_F32LE, {6, 2}, v.data(), H5T_NATIVE_FLOAT);
  });
  EXPECT_NE(e.find("/data/demo_1/actions: non-finite value"), std::string::npos) << e;
  EXPECT_NE(e.find("row 3"), std::string::npos) << e;

  e = corrupt_and_read("rank", [](hid_t f) {
    std::vector<float> v(4, 0.0f);
    replace_dataset(f, "data/demo_0/obs/vel", H5T_IEEE_F32LE, {4}, v.data(), H5T_NATIVE_FLOAT);
  });
  EXPECT_NE(e.find("/data/demo_0/obs/vel: expected a 2-D array"), std::string::npos) << e;

  e = corrupt_and_read("width", [](hid_t f) {
    std::vector<float> v(6 * 3, 0.0f);
    replace_dataset(f, "data/demo_1/obs/pos", H5T_IEEE_F32LE, {6, 3}, v.data(), H5T_NATIVE_FLOAT);
  });
  EXPECT_NE(e.find("/data/demo_1/obs/pos: width 3, but earlier demos have 2"), std::string::npos) << e;

  e = corrupt_and_read("rewards", [](hid_t f) {
    std::vector<float> v(3, 0.0f);
    replace_dataset(f, "data/demo_0/rewards", H5T_IEEE_F32LE, {3}, v.data(), H5T_NATIVE_FLOAT);
  });
  EXPECT_NE(e.find("/data/demo_0/rewards"), std::string::npos) << e;

  e = corrupt_and_read("num_samples", [](hid_t f) {
    const hid_t g = H5Gopen2(f, "data/demo_0", H5P_DEFAULT);
    H5Adelete(g, "num_samples");
    const hid_t sp = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(g, "num_samples", H5T_STD_I64LE, sp, H5P_DEFAULT, H5P_DEFAULT);
    const long long v = 9;
    H5Awrite(a, H5T_NATIVE_LLONG, &v);
    H5Aclose(a);
    H5Sclose(sp);
    H5Gclose(g);
  });
  EXPECT_NE(e.find("/data/demo_0: attribute num_samples = 9"), std::string::npos) << e;

  e = corrupt_and_read("nodemos", [](hid_t f) {
    H5Ldelete(f, "data/demo_0", H5P_DEFAULT);
    H5Ldelete(f, "data/demo_1", H5P_DEFAULT);
  });
  EXPECT_NE(e.find("no demo_<i> groups"), std::string::npos) << e;

  EXPECT_NE(error_of([] { data::read_robomimic_hdf5("/nonexistent/file.hdf5"); }).find("/nonexistent/file.hdf5"),
            std::string::npos);
  const std::string junk = tmp_path("junk.hdf5");
  { FILE* f = std::fopen(junk.c_str(), "w"); std::fputs("not hdf5", f); std::fclose(f); }
  EXPECT_NE(error_of([&] { data::read_robomimic_hdf5(junk); }).find("not an HDF5 file"), std::string::npos);
}

TEST(Dataset, WriterRejectsInconsistentEpisodes) {
  DemoSet set = make_set({3});
  set.episodes[0].actions.pop_back();
  const std::string path = tmp_path("bad_write.hdf5");
  const std::string e = error_of([&] { data::write_robomimic_hdf5(path, set); });
  EXPECT_NE(e.find("demo_0/actions"), std::string::npos) << e;
  EXPECT_FALSE(std::filesystem::exists(path));  // nothing half-written at the target
}

TEST(Dataset, NormalizationMinMaxAndZeroRange) {
  DemoSet set = make_set({3, 5});
  const Normalization n = data::compute_normalization(set, {"pos", "vel"});
  ASSERT_EQ(n.obs_min.size(), 3u);
  EXPECT_EQ(n.obs_min, (std::vector<float>{0.0f, -4.0f, 0.0f}));
  EXPECT_EQ(n.obs_max, (std::vector<float>{14.0f, 0.0f, 4.0f}));
  EXPECT_EQ(n.action_min, (std::vector<float>{0.0f, 0.0f}));
  EXPECT_EQ(n.action_max, (std::vector<float>{4.0f, 100.0f}));
  EXPECT_FLOAT_EQ(data::normalize_value(2.0f, 0.0f, 4.0f), 0.0f);
  EXPECT_FLOAT_EQ(data::normalize_value(4.0f, 0.0f, 4.0f), 1.0f);
  EXPECT_FLOAT_EQ(data::normalize_value(0.0f, 0.0f, 4.0f), -1.0f);
  EXPECT_EQ(data::normalize_value(3.0f, 3.0f, 3.0f), 0.0f);  // zero range -> 0
}

TEST(Dataset, ChunkWindowsStayInsideEpisodes) {
  // Lengths 5, 2 (shorter than Ta: no windows), 4; Ta = 3, To = 2.
  DemoSet set = make_set({5, 2, 4});
  const Normalization n = data::compute_normalization(set, {"vel", "pos"});
  data::ChunkDataset ds(set, {"vel", "pos"}, 3, 2, n);
  // Starts: episode 0: 0..2 (3), episode 1: none, episode 2: 0..1 (2).
  ASSERT_EQ(ds.size(), 5u);
  EXPECT_EQ(ds.indices()[0].start, 0);
  EXPECT_EQ(ds.indices()[2].start, 2);
  EXPECT_EQ(ds.indices()[3].start, 7);  // 5 + 2 stitched steps before episode 2
  EXPECT_EQ(ds.indices()[3].num_before_start, 0);
  EXPECT_EQ(ds.indices()[4].num_before_start, 1);
  nn::Mat<float> act, obs;
  ds.gather({0, 2, 4}, act, obs);
  ASSERT_EQ(act.rows(), 6);
  ASSERT_EQ(obs.rows(), 6);
  auto unnorm_vel = [&](float v) { return (v + 1.0f) / 2.0f * (n.obs_max[0] - n.obs_min[0]) + n.obs_min[0]; };
  auto unnorm_a0 = [&](float v) { return (v + 1.0f) / 2.0f * (n.action_max[0] - n.action_min[0]) + n.action_min[0]; };
  // Sample 0 (episode 0, start 0): actions steps 0,1,2; obs history [step 0 (repeated), step 0].
  EXPECT_NEAR(unnorm_a0(act(0, 0)), 0.0f, 1e-5);
  EXPECT_NEAR(unnorm_a0(act(4, 0)), 2.0f, 1e-5);
  EXPECT_NEAR(unnorm_vel(obs(0, 0)), 0.0f, 1e-5);
  EXPECT_NEAR(unnorm_vel(obs(3, 0)), 0.0f, 1e-5);
  // Sample 2 (episode 0, start 2): actions 2,3,4; history [step 1, step 2], newest last.
  EXPECT_NEAR(unnorm_a0(act(0, 1)), 2.0f, 1e-5);
  EXPECT_NEAR(unnorm_a0(act(4, 1)), 4.0f, 1e-5);
  EXPECT_NEAR(unnorm_vel(obs(0, 1)), 1.0f, 1e-5);
  EXPECT_NEAR(unnorm_vel(obs(3, 1)), 2.0f, 1e-5);
  // Sample 4 (episode 2, start 1): action dim 1 is 100 * 2 -> normalised 1.
  EXPECT_NEAR(act(1, 2), 1.0f, 1e-6);
  EXPECT_NEAR(unnorm_vel(obs(0, 2)), 0.0f, 1e-5);
  EXPECT_NEAR(unnorm_vel(obs(3, 2)), 1.0f, 1e-5);
  // Column order of obs follows the key order: "vel" first, then "pos" (2 wide).
  EXPECT_EQ(ds.obs_dim(), 3);
  EXPECT_THROW(data::ChunkDataset(set, {"vel"}, 6, 1, data::compute_normalization(set, {"vel"})),
               std::invalid_argument);
}

}  // namespace
}  // namespace dia::test
