#include "trainer/finetune/evaluate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "models/env.h"
#include "trainer/finetune/episode_success.h"
#include "runtime/policy.h"

namespace dia::finetune {

EvalResult evaluate_policy(const PolicyModel& model, const EvalOptions& opt) {
  std::string err;
  auto policy = Policy::create(model, &err);
  if (!policy) throw std::runtime_error("evaluate: " + err);
  // Rollouts feed the current observation only, as fine-tuning does (cond_steps 1 in every
  // paper config; finetune_config accepts no other value).
  if (policy->cond_steps() != 1)
    throw std::runtime_error("evaluate: cond_steps " + std::to_string(policy->cond_steps()) +
                             " is not supported (rollouts use cond_steps 1)");
  const int n_envs = std::max(1, std::min(opt.n_envs, opt.episodes));
  models::EnvOptions eo;
  eo.max_episode_steps = opt.max_episode_steps;
  eo.plant = opt.plant;
  eo.timing = opt.timing;
  eo.collision_check = opt.collision_check;
  eo.robot = opt.robot;
  models::VecEnv venv(opt.task, n_envs, std::min(opt.n_threads, n_envs), eo);
  if (venv.obs_dim() != policy->obs_dim() || venv.action_dim() != policy->action_dim())
    throw std::runtime_error("evaluate: the checkpoint's obs/action sizes do not match task " + opt.task);
  const SuccessRule succeeded = SuccessRule::make(
      opt.success_threshold >= 0 ? std::optional<double>(opt.success_threshold) : std::nullopt,
      venv.success_criterion() == models::Env::SuccessCriterion::kStepSuccess,
      venv.best_reward_threshold_for_success());
  SessionOptions so;
  so.seed = opt.seed;
  so.deterministic = opt.deterministic;
  so.max_batch = n_envs;
  so.threads = std::max(1, std::min(opt.n_threads, n_envs));  // the batch split: same bits
  Session sess(*policy, so);
  const int act_steps = policy->act_steps(), A = policy->action_size(), Da = policy->action_dim();
  const int max_decisions = (venv.max_episode_steps() + act_steps - 1) / act_steps;
  EvalResult r;
  std::vector<float> actions(static_cast<size_t>(n_envs) * A), exec(static_cast<size_t>(n_envs) * act_steps * Da);
  models::ChunkResults cr;
  for (int round = 0; r.episodes < opt.episodes; ++round) {
    std::vector<float> obs = venv.reset_all(opt.seed * 1000003ull + static_cast<uint64_t>(round));
    const int n_here = std::min(n_envs, opt.episodes - r.episodes);
    std::vector<double> ret(n_envs, 0.0), best(n_envs, -std::numeric_limits<double>::infinity());
    std::vector<int> first(n_envs, -1);
    std::vector<uint8_t> finished(n_envs, 0);
    std::vector<std::vector<float>> paths(n_envs);
    std::vector<uint8_t> collided(n_envs, 0);
    std::vector<std::array<int8_t, 3>> modes(n_envs, {{-1, -1, -1}});
    std::vector<std::vector<int>> orders(n_envs);
    std::vector<uint32_t> seen(n_envs, 0);
    for (int d = 0; d < max_decisions; ++d) {
      const char* msg = nullptr;
      if (sess.act_batch(n_envs, obs.data(), actions.data(), nullptr, &msg) != Status::kOk)
        throw std::runtime_error(std::string("evaluate: act_batch: ") + (msg ? msg : "error"));
      for (int e = 0; e < n_envs; ++e)
        std::copy(actions.begin() + static_cast<size_t>(e) * A,
                  actions.begin() + static_cast<size_t>(e) * A + act_steps * Da,
                  exec.begin() + static_cast<size_t>(e) * act_steps * Da);
      venv.step_chunks(exec.data(), exec.size(), act_steps, cr);
      for (int e = 0; e < n_envs; ++e) {
        if (finished[e]) continue;
        ret[e] += cr.reward[e];
        best[e] = std::max(best[e], cr.reward[e] / act_steps);  // DPPO: best chunk reward / act_steps
        for (const auto& info : cr.infos[e]) {
          if (info.success && first[e] < 0) first[e] = info.elapsed_steps;
          modes[e] = info.modes;  // latched: the last step's are the episode's
          if (opt.record_paths) {
            paths[e].push_back(info.eef_x);
            paths[e].push_back(info.eef_y);
            collided[e] = collided[e] || info.collided;
          }
          if (opt.record_completions) {
            for (int b = 0; b < 32; ++b)
              if ((info.completed & ~seen[e]) >> b & 1u) orders[e].push_back(b);
            seen[e] |= info.completed;
          }
        }
        if (cr.done[e]) finished[e] = 1;
      }
      obs = cr.obs;
      bool all = true;
      for (int e = 0; e < n_envs; ++e) all = all && finished[e];
      if (all) break;
    }
    for (int e = 0; e < n_here; ++e) {
      r.returns.push_back(ret[e]);
      r.success.push_back(succeeded(best[e], first[e]) ? 1 : 0);
      r.first_success_step.push_back(first[e]);
      r.modes.push_back(modes[e]);
      if (opt.record_paths) {
        r.paths.push_back(std::move(paths[e]));
        r.collided.push_back(collided[e]);
      }
      if (opt.record_completions) r.completion_orders.push_back(std::move(orders[e]));
    }
    r.episodes += n_here;
  }
  double s = 0, ss = 0, succ = 0, tfs = 0;
  int n_tfs = 0;
  for (int i = 0; i < r.episodes; ++i) {
    s += r.returns[i];
    succ += r.success[i];
    // Only episodes that succeed by the criterion above, so that the time to first
    // success and the success rate describe the same episodes.
    if (r.success[i] && r.first_success_step[i] >= 0) {
      tfs += r.first_success_step[i];
      ++n_tfs;
    }
  }
  r.mean_return = s / r.episodes;
  for (double x : r.returns) ss += (x - r.mean_return) * (x - r.mean_return);
  r.sd_return = r.episodes > 1 ? std::sqrt(ss / (r.episodes - 1)) : 0.0;
  r.success_rate = succ / r.episodes;
  r.mean_time_to_first_success = n_tfs ? tfs / n_tfs : std::numeric_limits<double>::quiet_NaN();
  return r;
}

std::array<std::array<int, 9>, 3> mode_counts(const EvalResult& r) {
  std::array<std::array<int, 9>, 3> c{};
  for (const auto& m : r.modes)
    for (int row = 0; row < 3; ++row)
      if (m[row] >= 0 && m[row] < 9) ++c[row][m[row]];
  return c;
}

}  // namespace dia::finetune
