// `dia import-d3il DIR --out F.hdf5 [--variant m1|m2|m3]`: D3IL's avoiding demonstrations
// (one pickle per episode) as a robomimic HDF5 dataset (docs/DATASETS.md "D3IL's
// demonstrations"). The pickles hold numpy arrays, so a Python tool reads them
// (scripts/import_d3il.py, compiled into the program and run with the system python3,
// which has Debian's numpy); it builds DPPO's observations and actions, applies DPPO's
// mode filter and hands the steps over as text. This side checks that text and writes
// the HDF5 with the trainer's atomic writer, so Python needs no HDF5 library.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "trainer/cli/commands.h"
#include "trainer/cli/output_path.h"
#include "trainer/cli/python_tool.h"
#include "trainer/dataset/robomimic_hdf5.h"

namespace dia::cli::embedded {
extern const char* const kImportD3ilPy;  // scripts/import_d3il.py
}

namespace dia::cli {
namespace {

struct ImportArgs {
  std::string dir, out, variant, python;
};

// Parses the tool's text (scripts/import_d3il.py documents it). Every malformed line is an
// error naming its line number: the HDF5 is written only from a complete, checked file.
data::DemoSet parse_episodes(const std::string& path, int* files_read,
                             std::vector<std::string>* dropped) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error("import-d3il: the reader wrote no output");
  std::string line;
  int ln = 0;
  auto fail = [&](const std::string& why) {
    throw std::runtime_error("import-d3il: reader output line " + std::to_string(ln) + ": " + why);
  };
  auto next = [&]() -> bool {
    if (!std::getline(f, line)) return false;
    ++ln;
    return true;
  };
  if (!next() || line != "dia-d3il 1") fail("expected the header 'dia-d3il 1'");
  int kept = 0;
  if (!next() || std::sscanf(line.c_str(), "kept %d of %d", &kept, files_read) != 2)
    fail("expected 'kept K of N'");
  data::DemoSet set;
  set.env_name = "avoid";
  set.action_dim = 2;
  bool ended = false;
  while (next()) {
    std::istringstream ls(line);
    std::string tag;
    ls >> tag;
    if (tag == "dropped") {
      dropped->push_back(line.substr(8));
    } else if (tag == "episode") {
      std::string name;
      int steps = 0;
      if (!(ls >> name >> steps) || steps < 1) fail("bad episode line");
      data::DemoEpisode ep;
      ep.num_samples = steps;
      ep.obs_width["state"] = 4;
      auto& obs = ep.obs["state"];
      obs.reserve(static_cast<std::size_t>(steps) * 4);
      ep.actions.reserve(static_cast<std::size_t>(steps) * 2);
      for (int t = 0; t < steps; ++t) {
        if (!next()) fail("episode " + name + " ends early");
        const char* c = line.c_str();
        for (int k = 0; k < 6; ++k) {
          char* e = nullptr;
          errno = 0;
          const float v = std::strtof(c, &e);
          if (e == c || errno == ERANGE || !std::isfinite(v)) fail("expected 6 finite numbers");
          (k < 4 ? obs : ep.actions).push_back(v);
          c = e;
        }
        while (*c == ' ') ++c;
        if (*c != '\0') fail("more than 6 numbers");
      }
      ep.dones.assign(static_cast<std::size_t>(steps), 0);
      ep.dones.back() = 1;
      set.episodes.push_back(std::move(ep));
    } else if (tag == "end") {
      ended = true;
      break;
    } else {
      fail("unexpected '" + tag + "'");
    }
  }
  if (!ended) fail("no 'end' line (truncated output)");
  if (static_cast<int>(set.episodes.size()) != kept) fail("episode count differs from 'kept'");
  return set;
}

void run_import(const ImportArgs& a) {
  if (!std::filesystem::is_directory(a.dir))
    throw std::invalid_argument("import-d3il: " + a.dir + ": not a directory");
  if (!a.variant.empty() && a.variant != "m1" && a.variant != "m2" && a.variant != "m3")
    throw std::invalid_argument("import-d3il: unknown --variant '" + a.variant +
                                "' (m1, m2 or m3)");
  prepare_output_file("--out", a.out);  // before the reader runs (output_path.h)
  const PythonTool tool("import-d3il", embedded::kImportD3ilPy, "import_d3il.py");
  const std::string text = (tool.dir() / "episodes.txt").string();
  std::vector<std::string> args = {a.dir, "--out", text};
  if (!a.variant.empty()) {
    args.push_back("--variant");
    args.push_back(a.variant);
  }
  tool.run(a.python, args);
  int files = 0;
  std::vector<std::string> dropped;
  data::DemoSet set = parse_episodes(text, &files, &dropped);
  long long steps = 0;
  std::vector<int> lengths;
  for (const auto& e : set.episodes) {
    steps += e.num_samples;
    lengths.push_back(e.num_samples);
  }
  std::sort(lengths.begin(), lengths.end());
  set.env_args = "{\"env_name\": \"avoid\", \"source\": \"d3il\", \"variant\": \"" +
                 (a.variant.empty() ? std::string("all") : a.variant) +
                 "\", \"files_read\": " + std::to_string(files) +
                 ", \"obs_dim\": 4, \"action_dim\": 2, \"max_episode_steps\": 100, "
                 "\"obs_keys\": [\"state\"]}";
  data::write_robomimic_hdf5(a.out, set);
  std::printf("dia import-d3il: %s -> %s (%s)\n", a.dir.c_str(), a.out.c_str(),
              a.variant.empty() ? "no filter" : ("DPPO's " + a.variant + " filter").c_str());
  std::printf("  kept %zu of %d files, steps %lld, length min %d / median %d / max %d\n",
              set.episodes.size(), files, steps, lengths.front(), lengths[lengths.size() / 2],
              lengths.back());
  for (const auto& d : dropped) std::printf("  dropped %s\n", d.c_str());
}

}  // namespace

void add_import_d3il_command(CLI::App& app) {
  auto args = std::make_shared<ImportArgs>();
  args->python = default_python();
  auto* cmd = app.add_subcommand(
      "import-d3il", "Convert D3IL avoiding demonstrations (pickles) to robomimic HDF5");
  cmd->add_option("dir", args->dir, "directory of D3IL per-episode pickle files")->required();
  cmd->add_option("--out", args->out, "output .hdf5 file")->required();
  cmd->add_option("--variant", args->variant,
                  "apply DPPO's mode filter: m1, m2 or m3 (default: keep all)");
  cmd->add_option("--python", args->python,
                  "Python 3 with numpy (default $DIA_PYTHON or " DIA_PYTHON ")");
  cmd->callback([args] { run_import(*args); });
}

}  // namespace dia::cli
