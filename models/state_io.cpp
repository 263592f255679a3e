#include "models/state_io.h"

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace dia::models::state {

uint64_t fnv1a64(const uint8_t* data, std::size_t size) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (std::size_t i = 0; i < size; ++i) {
    h ^= data[i];
    h *= 0x100000001b3ull;
  }
  return h;
}

// ---------------------------------------------------------------------------- Writer
Writer::Writer(uint64_t magic, const std::string& task) {
  u64(magic);
  u64(task.size());
  b_.insert(b_.end(), task.begin(), task.end());
}

void Writer::u64(uint64_t v) {
  for (int i = 0; i < 8; ++i) b_.push_back(static_cast<uint8_t>(v >> (8 * i)));
}

void Writer::f64(double v) {
  uint64_t u;
  std::memcpy(&u, &v, 8);
  u64(u);
}

void Writer::f64s(const double* v, std::size_t n) {
  u64(n);
  for (std::size_t i = 0; i < n; ++i) f64(v[i]);
}

void Writer::bytes(const std::vector<uint8_t>& b) {
  u64(b.size());
  b_.insert(b_.end(), b.begin(), b.end());
}

void Writer::episode_header(int64_t max_steps, bool started, bool done) {
  i64(max_steps);
  u64(started ? 1 : 0);
  u64(done ? 1 : 0);
}

std::vector<uint8_t> Writer::finish() {
  const uint64_t h = fnv1a64(b_.data(), b_.size());
  u64(h);
  return std::move(b_);
}

// ---------------------------------------------------------------------------- Reader
Reader::Reader(const uint8_t* data, std::size_t size, uint64_t magic, const std::string& task,
               std::string what)
    : data_(data), end_(size), what_(std::move(what)) {
  if (data == nullptr || size < 24) fail("buffer too short (" + std::to_string(size) + " bytes)");
  end_ = size - 8;
  if (u64() != magic) fail("bad magic (not a state buffer of this kind or format version)");
  uint64_t stored = 0;
  for (int i = 0; i < 8; ++i) stored |= static_cast<uint64_t>(data[end_ + i]) << (8 * i);
  if (fnv1a64(data, end_) != stored) fail("checksum mismatch (corrupted or truncated buffer)");
  const uint64_t n = u64();
  need(n);
  const std::string name(reinterpret_cast<const char*>(data_ + pos_), n);
  pos_ += n;
  if (name != task) fail("the state is of task '" + name + "', this env is '" + task + "'");
}

void Reader::fail(const std::string& msg) const {
  throw std::invalid_argument(what_ + ": " + msg);
}

void Reader::need(std::size_t n) {
  if (end_ - pos_ < n) fail("truncated buffer");
}

uint64_t Reader::u64() {
  need(8);
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(data_[pos_ + i]) << (8 * i);
  pos_ += 8;
  return v;
}

double Reader::f64() {
  const uint64_t u = u64();
  double v;
  std::memcpy(&v, &u, 8);
  return v;
}

std::vector<double> Reader::f64s(std::size_t n, const char* field) {
  const uint64_t got = u64();
  if (got != n) {
    fail(std::string(field) + " has " + std::to_string(got) + " values, this model needs " +
         std::to_string(n));
  }
  std::vector<double> v(n);
  for (auto& x : v) {
    x = f64();
    if (!std::isfinite(x)) fail(std::string(field) + " holds a non-finite value");
  }
  return v;
}

std::vector<uint8_t> Reader::bytes() {
  const uint64_t n = u64();
  need(n);
  std::vector<uint8_t> b(data_ + pos_, data_ + pos_ + n);
  pos_ += n;
  return b;
}

bool Reader::flag(const char* what) {
  const uint64_t v = u64();
  if (v > 1) fail(std::string("bad ") + what + " flag");
  return v != 0;
}

Reader::EpisodeHeader Reader::episode_header(int64_t max_steps) {
  const int64_t saved = i64();
  if (saved != max_steps)
    fail("the state's episode length is " + std::to_string(saved) + ", this env's " + std::to_string(max_steps));
  EpisodeHeader h;
  h.started = flag("started");
  h.done = flag("done");
  if (h.done && !h.started) fail("done without started");
  return h;
}

void Reader::expect_end() {
  if (pos_ != end_) fail(std::to_string(end_ - pos_) + " unexpected trailing bytes");
}

// ---------------------------------------------------------------------------- mjData
namespace {
std::size_t sz(int n) { return static_cast<std::size_t>(n); }
}  // namespace

void write_mj_state(Writer& w, const mjModel* m, const mjData* d) {
  w.f64(d->time);
  w.f64s(d->qpos, sz(m->nq));
  w.f64s(d->qvel, sz(m->nv));
  w.f64s(d->act, sz(m->na));
  w.f64s(d->qacc_warmstart, sz(m->nv));
  w.f64s(d->ctrl, sz(m->nu));
  w.f64s(d->qfrc_applied, sz(m->nv));
  w.f64s(d->xfrc_applied, sz(6 * m->nbody));
  w.f64s(d->mocap_pos, sz(3 * m->nmocap));
  w.f64s(d->mocap_quat, sz(4 * m->nmocap));
  w.f64s(d->userdata, sz(m->nuserdata));
  w.f64s(d->xpos, sz(3 * m->nbody));
  w.f64s(d->xquat, sz(4 * m->nbody));
  w.f64s(d->xmat, sz(9 * m->nbody));
  w.f64s(d->xipos, sz(3 * m->nbody));
  w.f64s(d->ximat, sz(9 * m->nbody));
  w.f64s(d->xanchor, sz(3 * m->njnt));
  w.f64s(d->xaxis, sz(3 * m->njnt));
  w.f64s(d->geom_xpos, sz(3 * m->ngeom));
  w.f64s(d->geom_xmat, sz(9 * m->ngeom));
  w.f64s(d->site_xpos, sz(3 * m->nsite));
  w.f64s(d->site_xmat, sz(9 * m->nsite));
  w.u64(mjNWARNING);
  for (int k = 0; k < mjNWARNING; ++k) {
    w.i64(d->warning[k].lastinfo);
    w.i64(d->warning[k].number);
  }
}

MjState read_mj_state(Reader& r, const mjModel* m) {
  MjState s;
  s.time = r.f64();
  if (!std::isfinite(s.time)) r.fail("time is not finite");
  s.qpos = r.f64s(sz(m->nq), "qpos");
  s.qvel = r.f64s(sz(m->nv), "qvel");
  s.act = r.f64s(sz(m->na), "act");
  s.qacc_warmstart = r.f64s(sz(m->nv), "qacc_warmstart");
  s.ctrl = r.f64s(sz(m->nu), "ctrl");
  s.qfrc_applied = r.f64s(sz(m->nv), "qfrc_applied");
  s.xfrc_applied = r.f64s(sz(6 * m->nbody), "xfrc_applied");
  s.mocap_pos = r.f64s(sz(3 * m->nmocap), "mocap_pos");
  s.mocap_quat = r.f64s(sz(4 * m->nmocap), "mocap_quat");
  s.userdata = r.f64s(sz(m->nuserdata), "userdata");
  s.xpos = r.f64s(sz(3 * m->nbody), "xpos");
  s.xquat = r.f64s(sz(4 * m->nbody), "xquat");
  s.xmat = r.f64s(sz(9 * m->nbody), "xmat");
  s.xipos = r.f64s(sz(3 * m->nbody), "xipos");
  s.ximat = r.f64s(sz(9 * m->nbody), "ximat");
  s.xanchor = r.f64s(sz(3 * m->njnt), "xanchor");
  s.xaxis = r.f64s(sz(3 * m->njnt), "xaxis");
  s.geom_xpos = r.f64s(sz(3 * m->ngeom), "geom_xpos");
  s.geom_xmat = r.f64s(sz(9 * m->ngeom), "geom_xmat");
  s.site_xpos = r.f64s(sz(3 * m->nsite), "site_xpos");
  s.site_xmat = r.f64s(sz(9 * m->nsite), "site_xmat");
  if (r.u64() != mjNWARNING) r.fail("warning table size differs (another MuJoCo version?)");
  for (auto& v : s.warnings) v = static_cast<int>(r.i64());
  return s;
}

void apply_mj_state(const MjState& s, const mjModel* m, mjData* d) {
  auto put = [](const std::vector<double>& v, mjtNum* dst) {
    std::copy(v.begin(), v.end(), dst);
  };
  d->time = s.time;
  put(s.qpos, d->qpos);
  put(s.qvel, d->qvel);
  put(s.act, d->act);
  put(s.ctrl, d->ctrl);
  put(s.qfrc_applied, d->qfrc_applied);
  put(s.xfrc_applied, d->xfrc_applied);
  put(s.mocap_pos, d->mocap_pos);
  put(s.mocap_quat, d->mocap_quat);
  put(s.userdata, d->userdata);
  put(s.qacc_warmstart, d->qacc_warmstart);
  mj_forward(m, d);
  put(s.qpos, d->qpos);
  put(s.qacc_warmstart, d->qacc_warmstart);
  put(s.xpos, d->xpos);
  put(s.xquat, d->xquat);
  put(s.xmat, d->xmat);
  put(s.xipos, d->xipos);
  put(s.ximat, d->ximat);
  put(s.xanchor, d->xanchor);
  put(s.xaxis, d->xaxis);
  put(s.geom_xpos, d->geom_xpos);
  put(s.geom_xmat, d->geom_xmat);
  put(s.site_xpos, d->site_xpos);
  put(s.site_xmat, d->site_xmat);
  for (int k = 0; k < mjNWARNING; ++k) {
    d->warning[k].lastinfo = s.warnings[static_cast<std::size_t>(2 * k)];
    d->warning[k].number = s.warnings[static_cast<std::size_t>(2 * k + 1)];
  }
}

}  // namespace dia::models::state
