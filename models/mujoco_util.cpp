#include "models/mujoco_util.h"

#include <cstdio>
#include <cstring>
#include <mutex>
#include <stdexcept>

namespace dia::models {

namespace {
// MuJoCo's default warning handler also appends to MUJOCO_LOG.TXT in the working directory;
// a library must not write files it was not asked to. The tasks report what matters
// (check_sim_warnings throws, Kitchen ends the episode), so a warning goes to stderr only.
void warning_to_stderr(const char* msg) { std::fprintf(stderr, "MuJoCo warning: %s\n", msg); }
}  // namespace

ModelPtr compile_mjcf(const std::string& name, const char* xml) { return compile_mjcf(name, xml, {}); }

ModelPtr compile_mjcf(const std::string& name, const char* xml, const std::vector<MjcfFile>& includes) {
  // MuJoCo 2.2 does not document its XML compiler as re-entrant; two tasks' first envs may
  // be built on different threads, so compile one scene at a time.
  static std::mutex compile_mutex;
  std::lock_guard<std::mutex> lock(compile_mutex);
  mju_user_warning = warning_to_stderr;
  // mjVFS holds 2000 file names of 1000 bytes: too large for the stack.
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  auto add_file = [&](const std::string& file, const char* text) {
    const int size = static_cast<int>(std::strlen(text));
    if (mj_makeEmptyFileVFS(vfs.get(), file.c_str(), size) != 0) {
      mj_deleteVFS(vfs.get());
      throw std::runtime_error("cannot create the in-memory file '" + file + "' for scene '" + name + "'");
    }
    const int idx = mj_findFileVFS(vfs.get(), file.c_str());
    std::memcpy(vfs->filedata[idx], text, static_cast<std::size_t>(size));
  };
  const std::string file = name + ".xml";
  add_file(file, xml);
  for (const auto& [inc, text] : includes) add_file(inc, text);
  char err[1024] = {0};
  mjModel* m = mj_loadXML(file.c_str(), vfs.get(), err, sizeof(err));
  mj_deleteVFS(vfs.get());
  if (!m) throw std::runtime_error("MuJoCo cannot compile scene '" + name + "': " + err);
  return ModelPtr(m, [](const mjModel* p) { mj_deleteModel(const_cast<mjModel*>(p)); });
}

DataPtr make_data(const mjModel* m) {
  mjData* d = mj_makeData(m);
  if (!d) throw std::runtime_error("mj_makeData failed (out of memory?)");
  return DataPtr(d);
}

int require_id(const mjModel* m, int type, const char* name) {
  const int id = mj_name2id(m, type, name);
  if (id < 0) throw std::runtime_error(std::string("scene lacks element '") + name + "'");
  return id;
}

namespace {
constexpr int kBadStateWarnings[] = {mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC, mjWARN_BADCTRL};
}

void check_sim_warnings(const std::string& task, const mjData* d) {
  for (int w : kBadStateWarnings) {
    if (d->warning[w].number > 0) {
      throw std::runtime_error(task + ": the simulation became unstable (MuJoCo warning " +
                               std::to_string(w) + ")");
    }
  }
}

bool sim_diverged(const mjData* d) {
  for (int w : kBadStateWarnings)
    if (d->warning[w].number > 0) return true;
  return false;
}

}  // namespace dia::models
