// robomimic HDF5 reader and writer over the HDF5 C API (serial libhdf5, Debian).
#include "trainer/dataset/robomimic_hdf5.h"

#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <vector>

#include "runtime/io/file_io.h"

namespace dia::data {
namespace {

// Silences libhdf5's own error stack printing for the scope: we report errors ourselves,
// with the demo and field named.
class QuietHdf5 {
 public:
  QuietHdf5() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietHdf5() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

// RAII for hid_t handles.
class Handle {
 public:
  Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  ~Handle() {
    if (id_ >= 0) close_(id_);
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  hid_t get() const { return id_; }
  bool ok() const { return id_ >= 0; }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

// ---- writing ------------------------------------------------------------------------
void write_int_attr(hid_t obj, const char* name, long long v, const std::string& ctx) {
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  Handle attr(H5Acreate2(obj, name, H5T_STD_I64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!attr.ok() || H5Awrite(attr.get(), H5T_NATIVE_LLONG, &v) < 0) throw std::runtime_error(ctx + ": attribute " + name);
}

void write_string_attr(hid_t obj, const char* name, const std::string& v, const std::string& ctx) {
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), std::max<size_t>(v.size(), 1));
  H5Tset_strpad(type.get(), H5T_STR_NULLPAD);
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  Handle attr(H5Acreate2(obj, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  const std::string buf = v.empty() ? std::string(1, '\0') : v;
  if (!attr.ok() || H5Awrite(attr.get(), type.get(), buf.data()) < 0)
    throw std::runtime_error(ctx + ": attribute " + name);
}

void write_dataset(hid_t loc, const char* name, hid_t file_type, hid_t mem_type, int rank, const hsize_t* dims,
                   const void* data, const std::string& ctx) {
  Handle space(H5Screate_simple(rank, dims, nullptr), H5Sclose);
  Handle ds(H5Dcreate2(loc, name, file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose);
  if (!ds.ok()) throw std::runtime_error(ctx + "/" + name + ": cannot create dataset");
  const bool empty = dims[0] == 0;
  if (!empty && H5Dwrite(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
    throw std::runtime_error(ctx + "/" + name + ": cannot write dataset");
}

void write_contents_to(hid_t file, const DemoSet& set);

// Builds the whole file in memory (HDF5's core driver, no backing store) and returns its
// image. libhdf5 then never touches the disk: on a full disk, its own close path used to
// fail half-way and crash at exit in H5F__close_cb (issue 12); plain POSIX writes (runtime/io)
// fail cleanly instead. Demonstration sets are a few MB to tens of MB.
std::vector<unsigned char> build_image(const DemoSet& set) {
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (!fapl.ok() || H5Pset_fapl_core(fapl.get(), size_t{1} << 20, /*backing_store=*/0) < 0)
    throw std::runtime_error("cannot set up HDF5's in-memory driver");
  Handle file(H5Fcreate("dia-demos-in-memory.hdf5", H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), H5Fclose);
  if (!file.ok()) throw std::runtime_error("cannot create the in-memory HDF5 file");
  write_contents_to(file.get(), set);
  if (H5Fflush(file.get(), H5F_SCOPE_GLOBAL) < 0) throw std::runtime_error("flush failed");
  const ssize_t n = H5Fget_file_image(file.get(), nullptr, 0);
  if (n <= 0) throw std::runtime_error("cannot size the HDF5 file image");
  std::vector<unsigned char> image(static_cast<size_t>(n));
  if (H5Fget_file_image(file.get(), image.data(), image.size()) != n)
    throw std::runtime_error("cannot copy the HDF5 file image");
  return image;
}

void write_contents_to(hid_t file, const DemoSet& set) {
  Handle data(H5Gcreate2(file, "data", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  if (!data.ok()) throw std::runtime_error("cannot create group /data");
  long long total = 0;
  for (const auto& e : set.episodes) total += e.num_samples;
  write_int_attr(data.get(), "total", total, "/data");
  write_string_attr(data.get(), "env_args", set.env_args, "/data");
  write_string_attr(data.get(), "env_name", set.env_name, "/data");
  for (size_t i = 0; i < set.episodes.size(); ++i) {
    const DemoEpisode& ep = set.episodes[i];
    const std::string name = "demo_" + std::to_string(i);
    const std::string ctx = "/data/" + name;
    const hsize_t n = static_cast<hsize_t>(ep.num_samples);
    if (ep.num_samples < 0) throw std::runtime_error(ctx + ": num_samples < 0");
    if (set.action_dim <= 0) throw std::runtime_error("action_dim must be > 0");
    if (ep.actions.size() != n * static_cast<hsize_t>(set.action_dim))
      throw std::runtime_error(ctx + "/actions: " + std::to_string(ep.actions.size()) + " floats, expected " +
                               std::to_string(n) + " x " + std::to_string(set.action_dim));
    Handle g(H5Gcreate2(data.get(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    if (!g.ok()) throw std::runtime_error(ctx + ": cannot create group");
    write_int_attr(g.get(), "num_samples", ep.num_samples, ctx);
    Handle og(H5Gcreate2(g.get(), "obs", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    if (!og.ok()) throw std::runtime_error(ctx + "/obs: cannot create group");
    for (const auto& [key, values] : ep.obs) {
      const auto w = ep.obs_width.find(key);
      if (w == ep.obs_width.end() || w->second <= 0)
        throw std::runtime_error(ctx + "/obs/" + key + ": no positive width in obs_width");
      if (values.size() != n * static_cast<hsize_t>(w->second))
        throw std::runtime_error(ctx + "/obs/" + key + ": " + std::to_string(values.size()) + " floats, expected " +
                                 std::to_string(n) + " x " + std::to_string(w->second));
      const hsize_t dims[2] = {n, static_cast<hsize_t>(w->second)};
      write_dataset(og.get(), key.c_str(), H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, 2, dims, values.data(), ctx + "/obs");
    }
    const hsize_t adims[2] = {n, static_cast<hsize_t>(set.action_dim)};
    write_dataset(g.get(), "actions", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, 2, adims, ep.actions.data(), ctx);
    if (!ep.rewards.empty()) {
      if (ep.rewards.size() != n) throw std::runtime_error(ctx + "/rewards: length differs from num_samples");
      write_dataset(g.get(), "rewards", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, 1, &n, ep.rewards.data(), ctx);
    }
    if (!ep.dones.empty()) {
      if (ep.dones.size() != n) throw std::runtime_error(ctx + "/dones: length differs from num_samples");
      write_dataset(g.get(), "dones", H5T_STD_U8LE, H5T_NATIVE_UINT8, 1, &n, ep.dones.data(), ctx);
    }
  }
}

// ---- reading ------------------------------------------------------------------------
struct DsInfo {
  H5T_class_t cls;
  size_t size;
  std::vector<hsize_t> dims;
};

DsInfo info_of(hid_t ds) {
  DsInfo in{};
  Handle type(H5Dget_type(ds), H5Tclose);
  in.cls = H5Tget_class(type.get());
  in.size = H5Tget_size(type.get());
  Handle space(H5Dget_space(ds), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  in.dims.resize(rank > 0 ? rank : 0);
  if (rank > 0) H5Sget_simple_extent_dims(space.get(), in.dims.data(), nullptr);
  return in;
}

std::string type_name(const DsInfo& in) {
  const std::string bytes = std::to_string(in.size * 8);
  switch (in.cls) {
    case H5T_FLOAT: return "float" + bytes;
    case H5T_INTEGER: return "int" + bytes;
    case H5T_STRING: return "string";
    default: return "non-numeric type";
  }
}

bool link_exists(hid_t loc, const std::string& name) { return H5Lexists(loc, name.c_str(), H5P_DEFAULT) > 0; }

bool is_group(hid_t loc, const std::string& name) {
  H5O_info_t oi;
  if (!link_exists(loc, name)) return false;
  if (H5Oget_info_by_name(loc, name.c_str(), &oi, H5P_DEFAULT) < 0) return false;
  return oi.type == H5O_TYPE_GROUP;
}

std::vector<std::string> child_names(hid_t group) {
  std::vector<std::string> names;
  H5Literate(group, H5_INDEX_NAME, H5_ITER_INC, nullptr,
             [](hid_t, const char* name, const H5L_info_t*, void* op) -> herr_t {
               static_cast<std::vector<std::string>*>(op)->push_back(name);
               return 0;
             },
             &names);
  return names;
}

// Reads a float32 dataset of the expected rank; checks rows and finiteness.
std::vector<float> read_float_dataset(hid_t loc, const std::string& name, const std::string& field, int rank,
                                      hsize_t rows, hsize_t* width_out, bool require_f32) {
  if (!link_exists(loc, name)) throw std::runtime_error(field + ": missing");
  Handle ds(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!ds.ok()) throw std::runtime_error(field + ": not a dataset");
  const DsInfo in = info_of(ds.get());
  if (in.cls != H5T_FLOAT || (require_f32 && in.size != 4))
    throw std::runtime_error(field + ": expected dtype float32, got " + type_name(in));
  if (static_cast<int>(in.dims.size()) != rank)
    throw std::runtime_error(field + ": expected a " + std::to_string(rank) + "-D array, got " +
                             std::to_string(in.dims.size()) + "-D");
  if (in.dims[0] != rows)
    throw std::runtime_error(field + ": " + std::to_string(in.dims[0]) + " rows, but num_samples is " +
                             std::to_string(rows) + " (ragged lengths)");
  const hsize_t width = rank == 2 ? in.dims[1] : 1;
  if (rank == 2 && width == 0) throw std::runtime_error(field + ": width 0");
  if (width_out) *width_out = width;
  std::vector<float> v(rows * width);
  if (!v.empty() && H5Dread(ds.get(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
    throw std::runtime_error(field + ": read failed");
  for (size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i]))
      throw std::runtime_error(field + ": non-finite value (" + std::to_string(v[i]) + ") at row " +
                               std::to_string(i / width) + ", column " + std::to_string(i % width));
  return v;
}

std::string read_string_attr(hid_t obj, const char* name) {
  if (H5Aexists(obj, name) <= 0) return {};
  Handle attr(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
  Handle type(H5Aget_type(attr.get()), H5Tclose);
  if (H5Tget_class(type.get()) != H5T_STRING) return {};
  if (H5Tis_variable_str(type.get()) > 0) {
    char* s = nullptr;
    Handle mt(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(mt.get(), H5T_VARIABLE);
    if (H5Aread(attr.get(), mt.get(), &s) < 0 || !s) return {};
    std::string out(s);
    H5free_memory(s);
    return out;
  }
  const size_t n = H5Tget_size(type.get());
  std::string buf(n, '\0');
  if (H5Aread(attr.get(), type.get(), buf.data()) < 0) return {};
  buf.resize(std::strlen(buf.c_str()));
  return buf;
}

bool read_int_attr(hid_t obj, const char* name, long long* v) {
  if (H5Aexists(obj, name) <= 0) return false;
  Handle attr(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
  Handle type(H5Aget_type(attr.get()), H5Tclose);
  if (H5Tget_class(type.get()) != H5T_INTEGER) return false;
  return H5Aread(attr.get(), H5T_NATIVE_LLONG, v) >= 0;
}

}  // namespace

void write_robomimic_hdf5(const std::string& path, const DemoSet& set) {
  QuietHdf5 quiet;
  // A new dataset usually goes to a fresh folder (data/...): make it, as the checkpoint
  // writers do.
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  std::error_code ec;
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  if (ec) fail(path, "cannot create the directory " + parent.string() + ": " + ec.message());
  std::vector<unsigned char> image;
  try {
    image = build_image(set);
  } catch (const std::exception& e) {
    fail(path, std::string("building the demonstration file failed: ") + e.what());
  }
  // Plain POSIX writes (runtime/io): on a full disk the message names the cause
  // ("No space left on device") and the temporary file is removed.
  try {
    io::write_file_atomic(path, image.data(), image.size());
  } catch (const std::exception& e) {
    fail(path, std::string("writing demonstrations failed: ") + e.what());
  }
}

DemoSet read_robomimic_hdf5(const std::string& path, const std::vector<std::string>& keys) {
  QuietHdf5 quiet;
  if (::access(path.c_str(), R_OK) != 0) fail(path, "cannot read file (missing or no permission)");
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!file.ok()) fail(path, "not an HDF5 file");
  if (!is_group(file.get(), "data")) fail(path, "missing group /data");
  Handle data(H5Gopen2(file.get(), "data", H5P_DEFAULT), H5Gclose);
  DemoSet set;
  set.env_args = read_string_attr(data.get(), "env_args");
  set.env_name = read_string_attr(data.get(), "env_name");

  // demo_<i>, in numeric order (demo_10 after demo_9).
  std::vector<std::pair<long, std::string>> demos;
  for (const auto& n : child_names(data.get())) {
    if (n.rfind("demo_", 0) != 0) continue;
    char* end = nullptr;
    const long idx = std::strtol(n.c_str() + 5, &end, 10);
    if (end == n.c_str() + 5 || *end != '\0') continue;
    demos.emplace_back(idx, n);
  }
  std::sort(demos.begin(), demos.end());
  if (demos.empty()) fail(path, "/data holds no demo_<i> groups");

  std::vector<std::string> obs_keys = keys;
  std::map<std::string, hsize_t> widths;
  long long total = 0;
  for (const auto& [idx, name] : demos) {
    const std::string ctx = "/data/" + name;
    try {
      if (!is_group(data.get(), name)) throw std::runtime_error(ctx + ": not a group");
      Handle g(H5Gopen2(data.get(), name.c_str(), H5P_DEFAULT), H5Gclose);
      DemoEpisode ep;
      // Row count: the actions dataset, checked against num_samples when present.
      if (!link_exists(g.get(), "actions")) throw std::runtime_error(ctx + "/actions: missing");
      hsize_t rows = 0;
      {
        Handle ds(H5Dopen2(g.get(), "actions", H5P_DEFAULT), H5Dclose);
        if (!ds.ok()) throw std::runtime_error(ctx + "/actions: not a dataset");
        const DsInfo in = info_of(ds.get());
        if (in.dims.empty()) throw std::runtime_error(ctx + "/actions: scalar, expected [num_samples, action_dim]");
        rows = in.dims[0];
      }
      long long ns = 0;
      if (read_int_attr(g.get(), "num_samples", &ns) && static_cast<hsize_t>(ns) != rows)
        throw std::runtime_error(ctx + ": attribute num_samples = " + std::to_string(ns) + " but actions has " +
                                 std::to_string(rows) + " rows (ragged lengths)");
      if (rows == 0) throw std::runtime_error(ctx + ": empty episode (0 samples)");
      ep.num_samples = static_cast<int>(rows);
      hsize_t adim = 0;
      ep.actions = read_float_dataset(g.get(), "actions", ctx + "/actions", 2, rows, &adim, true);
      if (set.action_dim == 0) set.action_dim = static_cast<int>(adim);
      if (static_cast<int>(adim) != set.action_dim)
        throw std::runtime_error(ctx + "/actions: width " + std::to_string(adim) + ", but earlier demos have " +
                                 std::to_string(set.action_dim));
      if (!is_group(g.get(), "obs")) throw std::runtime_error(ctx + "/obs: missing group");
      Handle og(H5Gopen2(g.get(), "obs", H5P_DEFAULT), H5Gclose);
      if (obs_keys.empty()) {
        obs_keys = child_names(og.get());
        if (obs_keys.empty()) throw std::runtime_error(ctx + "/obs: no observation keys");
      }
      for (const auto& key : obs_keys) {
        hsize_t w = 0;
        ep.obs[key] = read_float_dataset(og.get(), key, ctx + "/obs/" + key, 2, rows, &w, true);
        auto it = widths.find(key);
        if (it == widths.end()) widths[key] = w;
        else if (it->second != w)
          throw std::runtime_error(ctx + "/obs/" + key + ": width " + std::to_string(w) +
                                   ", but earlier demos have " + std::to_string(it->second));
        ep.obs_width[key] = static_cast<int>(w);
      }
      if (link_exists(g.get(), "rewards"))
        ep.rewards = read_float_dataset(g.get(), "rewards", ctx + "/rewards", 1, rows, nullptr, false);
      if (link_exists(g.get(), "dones")) {
        Handle ds(H5Dopen2(g.get(), "dones", H5P_DEFAULT), H5Dclose);
        const DsInfo in = info_of(ds.get());
        if (in.cls != H5T_INTEGER)
          throw std::runtime_error(ctx + "/dones: expected an integer dtype (uint8), got " + type_name(in));
        if (in.dims.size() != 1 || in.dims[0] != rows)
          throw std::runtime_error(ctx + "/dones: expected [" + std::to_string(rows) + "] (ragged lengths)");
        ep.dones.resize(rows);
        if (H5Dread(ds.get(), H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, ep.dones.data()) < 0)
          throw std::runtime_error(ctx + "/dones: read failed");
      }
      total += ep.num_samples;
      set.episodes.push_back(std::move(ep));
    } catch (const std::runtime_error& e) {
      fail(path, e.what());
    }
  }
  long long attr_total = 0;
  if (read_int_attr(data.get(), "total", &attr_total) && attr_total != total)
    fail(path, "/data attribute total = " + std::to_string(attr_total) + " but the demos hold " +
                   std::to_string(total) + " samples");
  return set;
}

}  // namespace dia::data
