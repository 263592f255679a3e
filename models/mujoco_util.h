// Small MuJoCo helpers shared by the tasks: compile an embedded MJCF string once per
// process, own mjData, and turn MuJoCo's silent instability warnings into exceptions.
#pragma once

#include <mujoco/mujoco.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace dia::models {

using ModelPtr = std::shared_ptr<const mjModel>;

// Compiles `xml` (an MJCF document) through an in-memory VFS. Throws std::runtime_error
// with MuJoCo's message naming `name` on a compile error.
ModelPtr compile_mjcf(const std::string& name, const char* xml);
// The same with files the document includes (<include file="..."/>), given as (file name,
// MJCF text) pairs: a task scene including the Panda (models/arms/panda.xml).
using MjcfFile = std::pair<std::string, const char*>;
ModelPtr compile_mjcf(const std::string& name, const char* xml, const std::vector<MjcfFile>& includes);

struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using DataPtr = std::unique_ptr<mjData, DataDeleter>;
DataPtr make_data(const mjModel* m);

// Id of a named element; throws std::runtime_error if the scene lacks it (a scene/code
// mismatch is a programming error that must not silently index -1).
int require_id(const mjModel* m, int type, const char* name);

// MuJoCo reports NaN/Inf state as warnings and resets the data itself; a task must not
// continue from that silently. Throws std::runtime_error naming the task.
void check_sim_warnings(const std::string& task, const mjData* d);
// Whether MuJoCo raised any of those warnings (the non-throwing form, for a task that ends
// the episode instead: Kitchen, models/README.md "Kitchen").
bool sim_diverged(const mjData* d);

}  // namespace dia::models
