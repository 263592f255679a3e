// Env::save_state / restore_state and VecEnv's: a restored env (a fresh instance) steps
// bit-identically to the one that was saved, and a bad buffer is rejected with
// std::invalid_argument, leaving the env as it was.
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "models/avoid/avoid_env.h"
#include "models/env.h"
#include "models/lift/lift_env.h"
#include "models/rng.h"
#include "models/state_io.h"

using namespace dia::models;

namespace {

// Per-task random actions: Avoid drifts upwards through the obstacle rows (collisions and
// mode latching), Lift wanders down towards the table and the cube (contacts, grip).
std::vector<float> actions_for(const std::string& task, int steps, uint64_t seed) {
  Rng rng(seed);
  std::vector<float> a;
  for (int t = 0; t < steps; ++t) {
    if (task == "avoid") {
      a.push_back(static_cast<float>(rng.uniform(-0.012, 0.012)));
      a.push_back(static_cast<float>(rng.uniform(-0.006, 0.02)));
    } else {
      for (int k = 0; k < 7; ++k) {
        const double lo = k == 2 ? -1.0 : -0.6, hi = k == 2 ? 0.3 : 0.6;
        a.push_back(static_cast<float>(k == 6 ? rng.uniform(-1, 1) : rng.uniform(lo, hi)));
      }
    }
  }
  return a;
}

template <class T>
void append_bits(std::vector<uint8_t>& out, const T& v) {
  const auto* p = reinterpret_cast<const uint8_t*>(&v);
  out.insert(out.end(), p, p + sizeof(T));
}

// Everything a step reports, as bytes: obs, reward, flags, the whole StepInfo. Episodes
// that end are restarted with reset(seed + episode), so a trace can run past the end.
std::vector<uint8_t> trace(Env& env, const std::vector<float>& a, uint64_t seed) {
  const int da = env.action_dim();
  const int n = static_cast<int>(a.size()) / da;
  std::vector<uint8_t> out;
  uint64_t episode = 0;
  for (int t = 0; t < n; ++t) {
    if (env.done()) {
      const auto o = env.reset(seed + ++episode);
      for (float x : o) append_bits(out, x);
    }
    const StepResult r = env.step(a.data() + static_cast<std::size_t>(t) * da, static_cast<std::size_t>(da));
    for (float x : r.obs) append_bits(out, x);
    append_bits(out, r.reward);
    out.push_back(r.terminated);
    out.push_back(r.truncated);
    out.push_back(r.info.success);
    out.push_back(r.info.collision);
    out.push_back(r.info.collided);
    for (int8_t m : r.info.modes) append_bits(out, m);
    append_bits(out, r.info.eef_x);
    append_bits(out, r.info.eef_y);
    append_bits(out, r.info.elapsed_steps);
  }
  return out;
}

struct Case {
  std::string task;
  int warmup, steps;  // steps before the save, steps traced after it
  EnvOptions opt;
};

void round_trip(const Case& c) {
  auto env = make_env(c.task, c.opt);
  env->reset(21);
  const auto pre = actions_for(c.task, c.warmup, 5);
  trace(*env, pre, 21);
  const std::vector<uint8_t> saved = env->save_state();
  const std::vector<float> obs_at_save = env->observation();
  const auto post = actions_for(c.task, c.steps, 6);
  const auto expected = trace(*env, post, 100);

  // A fresh instance, restored.
  auto fresh = make_env(c.task, c.opt);
  fresh->restore_state(saved);
  EXPECT_EQ(fresh->observation(), obs_at_save);
  EXPECT_EQ(fresh->save_state(), saved);  // restore + save is the identity
  const auto got = trace(*fresh, post, 100);
  ASSERT_EQ(got.size(), expected.size());
  EXPECT_TRUE(got == expected) << c.task << ": restored env diverged";

  // The original env, moved on since, restored back in place.
  env->restore_state(saved);
  EXPECT_TRUE(trace(*env, post, 100) == expected) << c.task << ": in-place restore diverged";
}

// Saves at every step of a trace (episode ends included) and restores into a second env
// each time: the next step must match bit for bit. This catches state that only matters
// now and then (MuJoCo 2.2's mj_forward renormalises qpos quaternions, which changes a
// last bit on some steps only).
void restore_at_every_step(const std::string& task, int steps, const EnvOptions& opt) {
  auto env = make_env(task, opt);
  auto other = make_env(task, opt);
  env->reset(77);
  const auto a = actions_for(task, steps, 12);
  const int da = env->action_dim();
  for (int t = 0; t < steps; ++t) {
    if (env->done()) env->reset(77 + static_cast<uint64_t>(t));
    const auto s = env->save_state();
    other->restore_state(s);
    ASSERT_EQ(other->save_state(), s) << task << " step " << t;
    const std::vector<float> one(a.begin() + t * da, a.begin() + (t + 1) * da);
    ASSERT_EQ(trace(*other, one, 0), trace(*env, one, 0)) << task << " step " << t;
  }
}

void rejects_bad_buffers(const std::string& task, const std::string& other_task) {
  auto env = make_env(task);
  env->reset(3);
  trace(*env, actions_for(task, 7, 8), 3);
  const auto good = env->save_state();
  const auto post = actions_for(task, 12, 9);

  auto target = make_env(task);
  target->reset(4);
  trace(*target, actions_for(task, 3, 10), 4);
  const auto before = target->save_state();
  auto bad = [&](const std::vector<uint8_t>& b, const char* why) {
    EXPECT_THROW(target->restore_state(b), std::invalid_argument) << why;
    EXPECT_EQ(target->save_state(), before) << why << ": the env changed";
  };
  // Truncated, at several lengths.
  for (std::size_t len : {std::size_t{0}, std::size_t{7}, std::size_t{30}, good.size() / 2, good.size() - 1}) {
    bad(std::vector<uint8_t>(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(len)), "truncated");
  }
  EXPECT_THROW(target->restore_state(nullptr, 100), std::invalid_argument);
  // One flipped bit anywhere: magic, name, payload or checksum.
  for (std::size_t pos : {std::size_t{0}, std::size_t{12}, good.size() / 2, good.size() - 1}) {
    auto b = good;
    b[pos] ^= 0x10;
    bad(b, "corrupted");
  }
  // Extra bytes.
  {
    auto b = good;
    b.push_back(0);
    bad(b, "extended");
  }
  // Another task's state.
  {
    auto other = make_env(other_task);
    other->reset(1);
    try {
      target->restore_state(other->save_state());
      ADD_FAILURE() << "another task's state was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("task '" + other_task + "'"), std::string::npos) << e.what();
    }
    EXPECT_EQ(target->save_state(), before);
  }
  // A consistent buffer (valid checksum) of the same task with another episode length.
  {
    EnvOptions o;
    o.max_episode_steps = 17;
    auto shorter = make_env(task, o);
    shorter->reset(1);
    bad(shorter->save_state(), "episode length");
  }
  // The env still works, and the good buffer still restores it exactly.
  const auto ref = trace(*env, post, 50);
  target->restore_state(good);
  EXPECT_TRUE(trace(*target, post, 50) == ref);
}

}  // namespace

TEST(EnvState, AvoidRoundTripIsBitIdentical) {
  // Saved at step 40 (near row 1), traced 60 steps on: to the episode's end, with
  // collisions and latched modes.
  round_trip({"avoid", 40, 60, {}});
  // Across an episode end and a reset (short episodes).
  EnvOptions o;
  o.max_episode_steps = 30;
  round_trip({"avoid", 25, 20, o});
}

TEST(EnvState, AvoidTraceIsNotTrivial) {
  // The actions used above reach the obstacle rows: modes latch, some contact happens.
  AvoidEnv env;
  env.reset(0);
  const auto a = actions_for("avoid", 100, 5);
  bool collided = false;
  int latched = 0;
  for (int t = 0; t < 100; ++t) {
    const auto r = env.step(a.data() + 2 * t, 2);
    collided = collided || r.info.collided;
    latched = 0;
    for (int8_t m : r.info.modes) latched += m >= 0;
  }
  EXPECT_GE(latched, 2);
  EXPECT_TRUE(collided);
}

TEST(EnvState, LiftRoundTripIsBitIdentical) {
  round_trip({"lift", 30, 40, {}});
  // Across episode ends: reset re-randomises the cube in the model copy.
  EnvOptions o;
  o.max_episode_steps = 12;
  round_trip({"lift", 8, 20, o});
}

TEST(EnvState, AvoidRestoreAtEveryStep) {
  EnvOptions o;
  o.max_episode_steps = 40;
  restore_at_every_step("avoid", 100, o);
}

TEST(EnvState, LiftRestoreAtEveryStep) {
  EnvOptions o;
  o.max_episode_steps = 40;
  restore_at_every_step("lift", 100, o);
}

TEST(EnvState, RestoreBeforeResetAndNotStarted) {
  // An env that was never reset saves as such; restoring it makes step() throw again.
  auto fresh = make_env("avoid");
  const auto s = fresh->save_state();
  auto env = make_env("avoid");
  env->reset(0);
  env->restore_state(s);
  const float a[2] = {0, 0};
  EXPECT_THROW(env->step(a, 2), std::logic_error);
  env->reset(0);
  EXPECT_NO_THROW(env->step(a, 2));
}

TEST(EnvState, AvoidOtherOptionsRoundTrip) {
  // dia's original Avoid (stiff, post-step timing, substep collisions) and the tracking
  // plant with substep collisions: the tracking reference, the dead-time set-point and the
  // last observation are part of the state.
  EnvOptions legacy;
  legacy.plant = "stiff";
  legacy.timing = "post";
  legacy.collision_check = "substep";
  round_trip({"avoid", 40, 60, legacy});
  EnvOptions sub;
  sub.collision_check = "substep";
  round_trip({"avoid", 33, 40, sub});
  legacy.max_episode_steps = 40;
  restore_at_every_step("avoid", 60, legacy);
}

TEST(EnvState, AvoidRejectsAnotherConfiguration) {
  // A buffer saved by an env with another plant, timing, collision check or tracking
  // parameters is rejected and leaves the env unchanged.
  AvoidEnv target;
  target.reset(0);
  const float a[2] = {0.01f, 0.01f};
  target.step(a, 2);
  const auto before = target.save_state();
  std::vector<EnvOptions> others(3);
  others[0].plant = "stiff";
  others[1].timing = "post";
  others[2].collision_check = "substep";
  for (const auto& o : others) {
    AvoidEnv src(o);
    src.reset(0);
    EXPECT_THROW(target.restore_state(src.save_state()), std::invalid_argument);
    EXPECT_EQ(target.save_state(), before);
  }
  avoid::TrackingParams p;
  p.zeta = 0.3;
  AvoidEnv src(EnvOptions{}, p);
  src.reset(0);
  EXPECT_THROW(target.restore_state(src.save_state()), std::invalid_argument);
  EXPECT_EQ(target.save_state(), before);
}

TEST(EnvState, AvoidRejectsBadBuffers) { rejects_bad_buffers("avoid", "lift"); }
TEST(EnvState, LiftRejectsBadBuffers) { rejects_bad_buffers("lift", "avoid"); }

namespace {
std::vector<float> chunk(int n, int act, int da, int c) {
  Rng rng(300 + static_cast<uint64_t>(c));
  std::vector<float> a(static_cast<std::size_t>(n) * act * da);
  for (auto& v : a) v = static_cast<float>(rng.uniform(-0.5, 0.5));
  return a;
}
std::vector<uint8_t> vec_trace(VecEnv& v, int act, int c0, int chunks) {
  std::vector<uint8_t> out;
  ChunkResults r;
  for (int c = c0; c < c0 + chunks; ++c) {
    const auto a = chunk(v.num_envs(), act, v.action_dim(), c);
    v.step_chunks(a.data(), a.size(), act, r);
    for (float x : r.obs) append_bits(out, x);
    for (float x : r.final_obs) append_bits(out, x);
    for (double x : r.reward) append_bits(out, x);
    out.insert(out.end(), r.done.begin(), r.done.end());
    for (int s : r.steps_executed) append_bits(out, s);
  }
  return out;
}
}  // namespace

TEST(EnvState, VecEnvRoundTripCoversAutoReset) {
  // Lift, because its reset seed (derive_seed(seed, i, episode)) changes the cube: a
  // wrong episode index after the restore would change the auto-reset's first obs.
  // Episodes of 10 steps in chunks of 4: saved after 2 chunks (8 steps in), the next
  // chunk ends every episode and auto-resets (episode 1), and so on.
  EnvOptions o;
  o.max_episode_steps = 10;
  VecEnv a("lift", 3, 2, o);
  a.reset_all(41);
  vec_trace(a, 4, 0, 5);  // 20 steps: two episodes done, episode index 2, 0 steps in
  vec_trace(a, 4, 5, 2);  // 8 steps into episode 2
  const auto saved = a.save_state();
  const auto expected = vec_trace(a, 4, 7, 6);

  VecEnv b("lift", 3, 1, o);  // another thread count, never reset
  b.restore_state(saved);
  EXPECT_EQ(b.save_state(), saved);
  EXPECT_TRUE(vec_trace(b, 4, 7, 6) == expected);

  // The episode index matters: a VecEnv whose envs are restored one by one but whose own
  // bookkeeping is fresh (episode 0 again) diverges at the first auto-reset.
  VecEnv c("lift", 3, 1, o);
  VecEnv tmp("lift", 3, 1, o);
  tmp.restore_state(saved);
  {
    // The saved env states, with episode indices 0.
    state::Writer w(state::kVecEnvMagic, "lift");
    w.u64(3);
    w.i64(10);
    w.u64(41);
    w.u64(1);
    for (int i = 0; i < 3; ++i) w.u64(0);
    for (int i = 0; i < 3; ++i) w.bytes(tmp.env(i).save_state());
    c.restore_state(w.finish());
  }
  EXPECT_FALSE(vec_trace(c, 4, 7, 6) == expected);
}

TEST(EnvState, VecEnvAvoidRoundTrip) {
  VecEnv a("avoid", 4, 2);
  a.reset_all(9);
  vec_trace(a, 4, 0, 10);
  const auto saved = a.save_state();
  const auto expected = vec_trace(a, 4, 10, 20);  // past the 100-step episode end
  VecEnv b("avoid", 4, 2);
  b.restore_state(saved);
  EXPECT_TRUE(vec_trace(b, 4, 10, 20) == expected);
}

TEST(EnvState, VecEnvRejectsBadBuffers) {
  VecEnv a("avoid", 3, 1);
  a.reset_all(2);
  vec_trace(a, 4, 0, 3);
  const auto good = a.save_state();
  VecEnv b("avoid", 3, 1);
  b.reset_all(5);
  const auto before = b.save_state();
  auto bad = [&](const std::vector<uint8_t>& buf, const char* why) {
    EXPECT_THROW(b.restore_state(buf), std::invalid_argument) << why;
    EXPECT_EQ(b.save_state(), before) << why;
  };
  bad(std::vector<uint8_t>(good.begin(), good.end() - 3), "truncated");
  {
    auto buf = good;
    buf[buf.size() / 3] ^= 1;
    bad(buf, "corrupted");
  }
  VecEnv two("avoid", 2, 1);
  two.reset_all(0);
  bad(two.save_state(), "env count");
  VecEnv lift("lift", 3, 1);
  lift.reset_all(0);
  bad(lift.save_state(), "task");
  {
    // A well-formed VecEnv buffer whose env 2 holds a truncated env state: envs 0 and 1
    // accept theirs first, and must be rolled back.
    state::Writer w(state::kVecEnvMagic, "avoid");
    w.u64(3);
    w.i64(100);
    w.u64(2);
    w.u64(1);
    for (int i = 0; i < 3; ++i) w.u64(0);
    for (int i = 0; i < 2; ++i) w.bytes(a.env(i).save_state());
    auto s2 = a.env(2).save_state();
    s2.resize(s2.size() - 9);
    w.bytes(s2);
    bad(w.finish(), "bad env state");
  }
  // Still good.
  b.restore_state(good);
  EXPECT_EQ(b.save_state(), good);
}
