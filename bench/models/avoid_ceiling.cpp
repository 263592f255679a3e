// The highest return Avoid allows at a per-axis action bound, and where fine-tuned
// policies sit below it (models/README.md "Avoid: the return ceiling").
//
//   build/bin/dia_avoid_ceiling [--checkpoint F.dia]... [--bound B] [--bounds 0.008,0.01,...]
//                               [--episodes N] [--top K] [--require-success] [--plant P] [--timing
//                               T]
//                               [--demos]
//
// 1. The bound: --bound B (every axis +-B), else the first checkpoint's action
//    normalisation (a DPPO-style policy's action is clipped to [-1, 1] before it is
//    unnormalised with the dataset's min/max), else 0.0125 (the demonstrator's speed cap).
//    The scripted controller (avoid_scripted.h) searches its routes at that bound in the
//    default AvoidEnv (the study's: tracking plant, D3IL timing, step collision checks) and
//    prints the best ones.
// 2. A table: the best route's return, time to first success and collision vs the bound.
// 3. Per checkpoint: its stored action bounds and clip values, the ceiling at those bounds,
//    and --episodes rollouts with the deterministic and the exploring sampler through the
//    C ABI (include/dia.h), as `dia eval` rolls Avoid out: return, time to first success
//    and the per-step speeds of the desired position until it first passes y = 0.4.
// --demos: the same y-band pace for dia's scripted demonstration sets.
// --plant / --timing: another AvoidEnv than the study's (default: tracking, d3il).
// --require-success: exit status 1 unless the best route at the bound succeeds without a
// collision (the ctest models.avoid_ceiling).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench/models/avoid_scripted.h"
#include "dia.h"
#include "models/avoid/avoid_demos.h"
#include "models/avoid/avoid_env.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/normalization.h"

using dia::bench::ActionBounds;
using dia::bench::RouteResult;
namespace av = dia::models::avoid;

namespace {

std::vector<double> parse_list(const std::string& s) {
  std::vector<double> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::size_t used = 0;
    double x = 0;
    try {
      x = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != item.size() || !(x > 0) || !std::isfinite(x))
      throw std::invalid_argument("--bounds: '" + item + "' is not a positive number");
    v.push_back(x);
  }
  if (v.empty()) throw std::invalid_argument("--bounds: empty list");
  return v;
}

std::string bounds_text(const ActionBounds& b) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "x [%+.6f, %+.6f], y [%+.6f, %+.6f]", b.x_lo, b.x_hi, b.y_lo,
                b.y_hi);
  return buf;
}

void print_route(const RouteResult& r) {
  std::printf(
      "  %-40s return %7.2f | first success %3d | success %d | collided %d | modes %d/%d/%d | "
      "clearance %.4f"
      " | steps per y band %d/%d/%d/%d\n",
      r.route.label().c_str(), r.ret, r.first_success, r.success ? 1 : 0, r.collided ? 1 : 0,
      r.modes[0], r.modes[1], r.modes[2], r.min_clearance, r.band_steps[0], r.band_steps[1],
      r.band_steps[2], r.band_steps[3]);
}

struct Ckpt {
  dia::PolicyModel model;
  ActionBounds bounds;  // the raw actions of normalised -1 and +1
};

Ckpt read_checkpoint(const std::string& path) {
  Ckpt c;
  std::string err;
  if (!dia::checkpoint::read_file(path, &c.model, &err)) throw std::runtime_error(err);
  const auto& n = c.model.normalization;
  if (n.action_min.size() != 2 || n.action_max.size() != 2)
    throw std::runtime_error(path + ": not an Avoid checkpoint (action_dim " +
                             std::to_string(n.action_min.size()) + ")");
  c.bounds = {dia::unnormalize_value(-1.0f, n.action_min[0], n.action_max[0]),
              dia::unnormalize_value(1.0f, n.action_min[0], n.action_max[0]),
              dia::unnormalize_value(-1.0f, n.action_min[1], n.action_max[1]),
              dia::unnormalize_value(1.0f, n.action_min[1], n.action_max[1])};
  return c;
}

void check(dia_status s, const char* what) {
  if (s != DIA_OK) throw std::runtime_error(std::string(what) + ": " + dia_last_error_message());
}

struct RolloutStats {
  double ret = 0, first_success = 0, success = 0, collided = 0, mode5 = 0, row1_left = 0;
  int n_first = 0;
  // Until the desired y first passes 0.4 (all steps if it never does):
  double steps_to_goal = 0;             // env steps
  double dy = 0, adx = 0;               // mean per-step desired-position speeds
  double at_cap = 0;                    // share of those steps with dy >= 0.98 of the y bound
  double act_speed_y = 0;               // mean actual y speed over them
  int n_goal = 0;                       // episodes whose desired y passed 0.4
  double band_steps[4] = {0, 0, 0, 0};  // per episode, as RouteResult::band_steps
};

RolloutStats rollouts(const std::string& path, const ActionBounds& b, int episodes,
                      bool deterministic, const dia::models::EnvOptions& eo) {
  dia_policy* pol = nullptr;
  check(dia_policy_load_file(path.c_str(), &pol), "dia_policy_load_file");
  dia_policy_info info{};
  info.struct_size = sizeof info;
  check(dia_policy_get_info(pol, &info), "dia_policy_get_info");
  if (info.obs_dim != av::kObsDim || info.action_dim != av::kActionDim || info.cond_steps != 1) {
    dia_policy_free(pol);
    throw std::runtime_error(path + ": not an Avoid policy with cond_steps 1");
  }
  dia_session_params p = dia_session_default_params();
  p.deterministic = deterministic ? 1 : 0;
  dia_session* sess = nullptr;
  check(dia_session_create(pol, &p, &sess), "dia_session_create");
  const int H = info.horizon_steps, A = info.act_steps;
  std::vector<float> acts(static_cast<std::size_t>(H) * 2);
  RolloutStats st;
  double sum_dy = 0, sum_adx = 0, sum_cap = 0, sum_vy = 0;
  long n_steps = 0;
  for (int e = 0; e < episodes; ++e) {
    check(dia_session_reseed(sess, static_cast<uint64_t>(e)), "dia_session_reseed");
    dia::models::AvoidEnv env(eo);
    std::vector<float> obs = env.reset(0);
    double ret = 0;
    int first = -1;
    bool goal = false, collided = false;
    double best_chunk = -1e9;
    while (!env.done()) {
      check(dia_policy_act(sess, obs.data(), obs.size(), acts.data(), acts.size()),
            "dia_policy_act");
      double chunk = 0;
      for (int k = 0; k < A && !env.done(); ++k) {
        const double y0 = env.actual_y();
        const int band = dia::bench::y_band(env.desired_y());  // before the step, as run_route
        const float* a = acts.data() + 2 * k;
        const dia::models::StepResult s = env.step(a, 2);
        if (!goal) {
          if (band >= 0) st.band_steps[band] += 1;
          sum_dy += a[1];
          sum_adx += std::fabs(a[0]);
          sum_cap += a[1] >= 0.98 * b.y_hi ? 1 : 0;
          sum_vy += env.actual_y() - y0;
          ++n_steps;
          st.steps_to_goal += 1;
          if (env.desired_y() > av::kGoalY) {
            goal = true;
            ++st.n_goal;
          }
        }
        ret += s.reward;
        chunk += s.reward;
        if (s.info.success && first < 0) first = s.info.elapsed_steps;
        collided = collided || s.info.collided;
        obs = s.obs;
      }
      best_chunk = std::max(best_chunk, chunk / A);
    }
    const bool success = best_chunk >= av::kSuccessThreshold;
    st.ret += ret;
    st.success += success;
    if (success && first >= 0) {
      st.first_success += first;
      ++st.n_first;
    }
    st.collided += collided;
    st.mode5 += env.last_info().modes[2] == 5;
    st.row1_left += env.last_info().modes[0] == 0;
  }
  dia_session_free(sess);
  dia_policy_free(pol);
  st.ret /= episodes;
  st.success /= episodes;
  st.collided /= episodes;
  st.mode5 /= episodes;
  st.row1_left /= episodes;
  st.first_success = st.n_first ? st.first_success / st.n_first : std::nan("");
  st.steps_to_goal /= episodes;
  for (double& v : st.band_steps) v /= episodes;
  if (n_steps) {
    st.dy = sum_dy / n_steps;
    st.adx = sum_adx / n_steps;
    st.at_cap = sum_cap / n_steps;
    st.act_speed_y = sum_vy / n_steps;
  }
  return st;
}

// The pace of dia's scripted demonstration sets (`dia demos` defaults: 8 episodes, seed 0):
// the steps per desired-y band until the desired y first passes 0.4, per route.
void report_demos() {
  std::printf(
      "\ndia's demonstration sets (8 episodes, seed 0), steps per desired-y band until y > 0.4:\n");
  for (const char* v : {"m1", "m2", "m3"}) {
    const auto demos = av::make_demos(v, av::kDefaultEpisodes, 0);
    std::map<std::string, std::pair<int, std::array<double, 5>>> per;  // label -> n, bands + first
    for (const auto& d : demos) {
      auto& [n, acc] = per[d.label];
      ++n;
      for (int t = 0; t < d.num_steps; ++t) {
        const int band = dia::bench::y_band(d.obs[static_cast<std::size_t>(4 * t + 1)]);
        if (band < 0) {
          acc[4] += t;
          break;
        }
        acc[static_cast<std::size_t>(band)] += 1;
      }
    }
    for (const auto& [label, na] : per) {
      const auto& [n, a] = na;
      std::printf("  %s %s (%d): %.1f/%.1f/%.1f/%.1f, first desired y > 0.4 at step %.1f\n", v,
                  label.c_str(), n, a[0] / n, a[1] / n, a[2] / n, a[3] / n, a[4] / n);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Avoid: the return ceiling at a per-axis action bound, and fine-tuned policies against it"};
  std::vector<std::string> checkpoints;
  double bound = 0;
  std::string bounds_list = "0.008,0.010,0.0125,0.015,0.02";
  int episodes = 10, top = 5;
  bool require_success = false, demos = false;
  dia::models::EnvOptions eo;  // the study's env: tracking plant, D3IL timing, step checks
  app.add_option("--checkpoint", checkpoints, ".dia file(s) to report (repeatable)")
      ->check(CLI::ExistingFile);
  app.add_option("--bound", bound, "per-axis bound (default: the first checkpoint's, else 0.0125)")
      ->check(CLI::PositiveNumber);
  app.add_option("--bounds", bounds_list, "comma-separated bounds for the table");
  app.add_option("--episodes", episodes, "rollouts per checkpoint and sampler (default 10)")
      ->check(CLI::PositiveNumber);
  app.add_option("--top", top, "best routes to print (default 5)")->check(CLI::NonNegativeNumber);
  app.add_flag("--demos", demos, "also print the pace of dia's scripted demonstration sets");
  app.add_flag("--require-success", require_success,
               "exit 1 unless the best route succeeds without collision");
  app.add_option("--plant", eo.plant, "Avoid plant: tracking (default, the study's) or stiff")
      ->check(CLI::IsMember({"tracking", "stiff"}));
  app.add_option("--timing", eo.timing, "Avoid step timing: d3il (default, the study's) or post")
      ->check(CLI::IsMember({"d3il", "post"}));
  CLI11_PARSE(app, argc, argv);
  try {
    const std::vector<double> table = parse_list(bounds_list);
    std::vector<Ckpt> ck;
    for (const auto& c : checkpoints) ck.push_back(read_checkpoint(c));
    const ActionBounds b =
        bound > 0 ? ActionBounds::symmetric(bound)
                  : (ck.empty() ? ActionBounds::symmetric(av::kDemoSpeedCap) : ck[0].bounds);
    std::printf("AvoidEnv plant %s, timing %s, collision check %s, %d steps\n", eo.plant.c_str(),
                eo.timing.c_str(), eo.collision_check.c_str(), av::kMaxEpisodeSteps);
    std::printf(
        "bound %s (%s)\n", bounds_text(b).c_str(),
        bound > 0 ? "--bound" : (ck.empty() ? "the demonstrator's cap" : checkpoints[0].c_str()));
    const auto routes = dia::bench::search_routes(b, eo);
    std::printf("best %d of %zu routes:\n", std::min<int>(top, static_cast<int>(routes.size())),
                routes.size());
    for (int i = 0; i < top && i < static_cast<int>(routes.size()); ++i)
      print_route(routes[static_cast<std::size_t>(i)]);
    const RouteResult& best = routes.front();
    // The best route per side of the first obstacle (mode 0 left, 1 right; DPPO's M1-M3
    // demonstrations all pass it on the right), also among routes that keep the rod 5 mm
    // from every obstacle (the fastest ones graze).
    for (int m0 : {0, 1}) {
      for (double keep : {0.0, 0.005}) {
        for (const auto& r : routes) {
          if (r.modes[0] != m0 || r.collided || r.min_clearance < keep) continue;
          std::printf("best passing row 1 %s, clearance >= %.3f:\n",
                      m0 == 0 ? "left (mode 0)" : "right (mode 1)", keep);
          print_route(r);
          break;
        }
      }
    }
    std::printf("\nceiling vs per-axis bound (best route of the search):\n");
    std::printf(
        "| bound | return | first success (steps) | collided | route |\n|---|---|---|---|---|\n");
    for (double t : table) {
      const auto r = dia::bench::search_routes(ActionBounds::symmetric(t), eo).front();
      std::printf("| %.4f | %.2f | %d | %d | %s |\n", t, r.ret, r.first_success, r.collided ? 1 : 0,
                  r.route.label().c_str());
    }

    for (std::size_t i = 0; i < ck.size(); ++i) {
      const Ckpt& c = ck[i];
      const auto& n = c.model.normalization;
      const auto& q = c.model.ddpm;
      std::printf("\n%s\n", checkpoints[i].c_str());
      std::printf("  action_min (%.6f, %.6f) action_max (%.6f, %.6f): bound %s\n", n.action_min[0],
                  n.action_min[1], n.action_max[0], n.action_max[1], bounds_text(c.bounds).c_str());
      std::printf(
          "  denoised_clip_value %.3f, final_action_clip_value %s, min_sampling_denoising_std "
          "%.3f, "
          "randn_clip_value %.3f\n",
          q.denoised_clip_value,
          q.final_action_clip_value ? std::to_string(*q.final_action_clip_value).c_str() : "none",
          q.min_sampling_denoising_std, q.randn_clip_value);
      // Exploring sampling adds noise (std min_sampling_denoising_std, clipped at
      // randn_clip_value) after the last clipped denoised step; without a final clip a
      // single step can exceed the bound by that much, on average it does not.
      const float z =
          q.final_action_clip_value
              ? *q.final_action_clip_value
              : q.denoised_clip_value + q.randn_clip_value * q.min_sampling_denoising_std;
      std::printf("  largest exploring y step %.6f (normalised %.2f)\n",
                  dia::unnormalize_value(z, n.action_min[1], n.action_max[1]), z);
      const auto r = dia::bench::search_routes(c.bounds, eo).front();
      std::printf("  ceiling at its bound: return %.2f, first success %d, collided %d (%s)\n",
                  r.ret, r.first_success, r.collided ? 1 : 0, r.route.label().c_str());
      for (bool det : {true, false}) {
        const RolloutStats s = rollouts(checkpoints[i], c.bounds, episodes, det, eo);
        std::printf(
            "  %-13s %d episodes: return %.2f (gap %.2f) | success %.2f | first success %.1f | "
            "collided %.2f | "
            "mode 5 %.2f | row 1 left %.2f\n",
            det ? "deterministic" : "exploring", episodes, s.ret, r.ret - s.ret, s.success,
            s.first_success, s.collided, s.mode5, s.row1_left);
        std::printf(
            "  %-13s until desired y > 0.4: %.1f steps (%d of %d episodes get there), mean dy %.5f "
            "(%.0f%% of the bound), mean |dx| %.5f, dy at the bound on %.0f%% of the steps, actual "
            "dy %.5f\n",
            "", s.steps_to_goal, s.n_goal, episodes, s.dy, 100 * s.dy / c.bounds.y_hi, s.adx,
            100 * s.at_cap, s.act_speed_y);
        std::printf(
            "  %-13s steps per y band (start..row 1..row 2..row 3..0.4): %.1f/%.1f/%.1f/%.1f\n", "",
            s.band_steps[0], s.band_steps[1], s.band_steps[2], s.band_steps[3]);
      }
    }
    if (demos) report_demos();
    if (require_success && (!best.success || best.collided)) {
      std::fprintf(
          stderr,
          "avoid_ceiling: the best route at the bound does not succeed without collision\n");
      return 1;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "avoid_ceiling: %s\n", e.what());
    return 2;
  }
  return 0;
}
