// The byte format of Env::save_state / VecEnv::save_state (models/README.md "Saving and
// restoring an env"): little-endian, a 64-bit magic, the task name, the payload, then an
// FNV-1a 64 checksum of everything before it. Readers check magic, checksum and task name
// before any field is parsed and throw std::invalid_argument naming what does not match;
// a restore parses and validates the whole buffer before it changes anything.
#pragma once

#include <mujoco/mujoco.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace dia::models::state {

constexpr uint64_t kEnvMagic = 0x3153564e45414944ull;     // "DIAENVS1"
constexpr uint64_t kVecEnvMagic = 0x3153434556414944ull;  // "DIAVECS1"

uint64_t fnv1a64(const uint8_t* data, std::size_t size);

class Writer {
 public:
  // Starts a buffer: magic, then the task name.
  Writer(uint64_t magic, const std::string& task);
  void u64(uint64_t v);
  void i64(int64_t v) { u64(static_cast<uint64_t>(v)); }
  void f64(double v);
  void f64s(const double* v, std::size_t n);  // count, then the values
  void bytes(const std::vector<uint8_t>& b);  // count, then the bytes
  // The common header of a task's state, read back by Reader::episode_header.
  void episode_header(int64_t max_steps, bool started, bool done);
  // Appends the checksum and returns the buffer (the writer is spent).
  std::vector<uint8_t> finish();

 private:
  std::vector<uint8_t> b_;
};

class Reader {
 public:
  // Checks size, magic, checksum and task name; `what` prefixes every error message
  // (e.g. "avoid: restore_state").
  Reader(const uint8_t* data, std::size_t size, uint64_t magic, const std::string& task,
         std::string what);
  uint64_t u64();
  int64_t i64() { return static_cast<int64_t>(u64()); }
  double f64();
  // Reads a count-prefixed array that must hold exactly `n` values.
  std::vector<double> f64s(std::size_t n, const char* field);
  std::vector<uint8_t> bytes();
  // A 0/1 field; anything else fails naming `what`.
  bool flag(const char* what);
  // The common header of a task's state: its episode length (must equal `max_steps`), then
  // the started and done flags (done implies started).
  struct EpisodeHeader {
    bool started = false, done = false;
  };
  EpisodeHeader episode_header(int64_t max_steps);
  // Throws unless every payload byte was read.
  void expect_end();
  [[noreturn]] void fail(const std::string& msg) const;

 private:
  void need(std::size_t n);
  const uint8_t* data_;
  std::size_t end_;  // payload end (the checksum starts here)
  std::size_t pos_ = 0;
  std::string what_;
};

// The mjData fields a task's later steps read (MuJoCo 2.2 has no mj_getState): time,
// qpos, qvel, act, qacc_warmstart (the constraint solver's warm start changes its result
// bit-wise), ctrl, qfrc_applied, xfrc_applied, mocap_pos, mocap_quat, userdata and the
// warning counters; plus the outputs of mj_kinematics (xpos, xquat, xmat, xipos, ximat,
// xanchor, xaxis, geom_xpos, geom_xmat, site_xpos, site_xmat), which observations read
// between steps. They cannot simply be recomputed: MuJoCo 2.2's mj_forward normalises the
// quaternions in qpos in place, and normalising an already normalised quaternion again can
// change its last bit, so an extra mj_forward would move the state.
struct MjState {
  double time = 0;
  std::vector<double> qpos, qvel, act, qacc_warmstart, ctrl, qfrc_applied, xfrc_applied,
      mocap_pos, mocap_quat, userdata;
  std::vector<double> xpos, xquat, xmat, xipos, ximat, xanchor, xaxis, geom_xpos, geom_xmat,
      site_xpos, site_xmat;
  std::array<int, 2 * mjNWARNING> warnings{};  // (lastinfo, number) per warning
};
void write_mj_state(Writer& w, const mjModel* m, const mjData* d);
// Reads and validates (sizes match the model, values finite) without touching any mjData.
MjState read_mj_state(Reader& r, const mjModel* m);
// Copies the state into d and runs mj_forward (contacts and the other derived quantities
// are then consistent with it), then puts back what mj_forward overwrites: qpos (the
// quaternion renormalisation), qacc_warmstart (replaced by its own solution) and the
// kinematics outputs. The next mj_step then starts from exactly the saved inputs.
void apply_mj_state(const MjState& s, const mjModel* m, mjData* d);

}  // namespace dia::models::state
