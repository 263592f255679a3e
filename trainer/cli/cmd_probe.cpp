// `dia probe --checkpoint F [--task T] [--states 0,3,6] [--chains N] [--seed S] [--csv F]
//            [--shared-latent T [--shared-chains N] [--commit-dim D]]`: the inner-value probe
// of the paper's appendix "Probing the inner value over the denoising chain"
// (trainer/finetune/probe.h). One episode is rolled out with the exploring sampler.
// - At each decision of --states the policy samples --chains chains from s_t and the saved
//   critics read them; prints V(s), V_0, V_K := Qhat(s, a) and V_K - V_0 (chain means).
// - With --shared-latent T, at decision T it draws --shared-chains chains that share one
//   latent at fine-tuned position 0, splits them at the median of the executed chunk's mean
//   action along --commit-dim (Avoid: 0 = lateral x, raw units), and prints Qhat and every
//   V_k per group and the gap (right minus left), as the appendix's table does.
// - With --within-state N, instead: N rollout states (8 envs stepped with the exploring
//   sampler), --chains fresh chains at each, and the share of the variance of Qhat,
//   delta_{K-1} = V_K - V_{K-1} and A_in that lies between chains at one state (the part a
//   per-step credit can use; A_out is constant there). docs/FINETUNE.md, "The inner-value probe".
#include <algorithm>
#include <cstdio>
#include <memory>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

#include "models/env.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/policy.h"
#include "trainer/cli/commands.h"
#include "trainer/cli/output_path.h"
#include "trainer/cli/numeric_options.h"
#include "trainer/finetune/probe.h"

namespace dia::cli {

namespace {

struct Args {
  std::string checkpoint, task = "avoid", csv;
  std::vector<int> states{0, 3, 6, 9, 12, 15, 18, 21, 24};
  int chains = 16, shared_latent = -1, shared_chains = 400, commit_dim = 0, within_state = 0;
  double lambda_in = 0.95;
  unsigned long long seed = 0;
};

// The appendix's second table: one shared latent, groups split at the median commitment.
void print_shared_latent(const Args& a, const Policy& policy, Session& sess, finetune::ProbeCritics& critics,
                         const std::vector<float>& obs_n, const float* x0) {
  const int n = a.shared_chains, K = policy.ft_denoising_steps(), A = policy.action_size();
  const int act = policy.act_steps(), Da = policy.action_dim();
  const auto chains = finetune::shared_latent_chains(sess, obs_n.data(), x0, n, a.seed + 1);
  const auto v = critics.read_chains(obs_n.data(), chains.data(), n);
  // Commitment: mean over the executed rows of the emitted action (final clip, raw units).
  const auto& fc = policy.model().ddpm.final_action_clip_value;
  std::vector<float> last(static_cast<size_t>(n) * A), raw(static_cast<size_t>(n) * A);
  for (int i = 0; i < n; ++i)
    for (int e = 0; e < A; ++e) {
      const float x = chains[(static_cast<size_t>(i) * (K + 1) + K) * A + e];
      last[static_cast<size_t>(i) * A + e] = fc ? std::min(std::max(x, -*fc), *fc) : x;
    }
  policy.unnormalize_action(static_cast<size_t>(n), last.data(), raw.data());
  std::vector<double> commit(n, 0.0);
  for (int i = 0; i < n; ++i)
    for (int r = 0; r < act; ++r) commit[i] += raw[static_cast<size_t>(i) * A + r * Da + a.commit_dim] / act;
  std::vector<double> sorted = commit;
  std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.end());
  const double median = sorted[n / 2];
  std::vector<double> left(K + 1, 0.0), right(K + 1, 0.0);
  int nl = 0, nr = 0;
  for (int i = 0; i < n; ++i) {
    auto& g = commit[i] < median ? left : right;
    (commit[i] < median ? nl : nr) += 1;
    for (int k = 0; k <= K; ++k) g[k] += v[static_cast<size_t>(i) * (K + 1) + k];
  }
  if (nl == 0 || nr == 0) throw std::runtime_error("probe: every shared-latent chain has the same commitment");
  std::printf("\nshared latent at t = %d: %d chains, split at the median action[%d] = %+.4f (left %d, right %d)\n",
              a.shared_latent, n, a.commit_dim, median, nl, nr);
  std::printf("V(s) = %+.4f for every chain\n", critics.value(obs_n.data()));
  std::printf("%-12s %10s %10s %10s\n", "", "left", "right", "gap");
  auto row = [&](const std::string& name, int k) {
    const double l = left[k] / nl, r = right[k] / nr;
    std::printf("%-12s %+10.4f %+10.4f %+10.4f\n", name.c_str(), l, r, r - l);
  };
  row("Qhat(s,a)", K);
  for (int k = 0; k < K; ++k) row("V_" + std::to_string(k), k);
}

// D1: the within-state share of Qhat's, delta_{K-1}'s and A_in's variance.
void print_within_state(const Args& a, const Policy& policy, finetune::ProbeCritics& critics) {
  const int K = policy.ft_denoising_steps(), A = policy.action_size(), O = policy.obs_size();
  const int act = policy.act_steps(), Da = policy.action_dim(), n = a.chains, E = 8;
  if (n < 2) throw std::invalid_argument("--within-state needs --chains >= 2");
  models::VecEnv venv(a.task, E, 1);
  if (venv.obs_dim() != policy.obs_dim() || venv.action_dim() != Da)
    throw std::runtime_error("probe: the checkpoint's dimensions do not match task '" + a.task + "'");
  std::vector<float> obs = venv.reset_all(a.seed);
  SessionOptions so;
  so.seed = a.seed;
  so.deterministic = false;
  so.max_batch = n;
  Session sess(policy, so);
  std::vector<double> q, d_last, a_in;
  std::vector<std::vector<double>> a_in_k(static_cast<size_t>(K));  // per chain position k
  std::vector<float> obs_rep(static_cast<size_t>(n) * O), acts(static_cast<size_t>(n) * A),
      chain(static_cast<size_t>(n) * (K + 1) * A), on(O), exec(static_cast<size_t>(E) * act * Da);
  models::ChunkResults cr;
  int states = 0;
  while (states < a.within_state) {
    for (int e = 0; e < E; ++e) {
      for (int i = 0; i < n; ++i)
        std::copy_n(obs.begin() + static_cast<size_t>(e) * O, O, obs_rep.begin() + static_cast<size_t>(i) * O);
      if (sess.act_batch(n, obs_rep.data(), acts.data(), chain.data()) != Status::kOk)
        throw std::runtime_error("probe: act_batch failed");
      std::copy_n(acts.begin(), act * Da, exec.begin() + static_cast<size_t>(e) * act * Da);
      if (states >= a.within_state) continue;  // the other envs still need a chunk
      ++states;
      policy.normalize_obs(1, obs.data() + static_cast<size_t>(e) * O, on.data());
      const auto v = critics.read_chains(on.data(), chain.data(), n);
      const auto qh = critics.qhat(on.data(), chain.data(), n);
      for (int i = 0; i < n; ++i) {
        const double* vi = v.data() + static_cast<size_t>(i) * (K + 1);
        q.push_back(qh[i]);
        d_last.push_back(vi[K] - vi[K - 1]);
        double run = 0;  // A_in_k = delta_k + lambda_in A_in_{k+1} (SPEC 6.3), no discount
        std::vector<double> ai(K);
        for (int k = K - 1; k >= 0; --k) ai[k] = run = (vi[k + 1] - vi[k]) + a.lambda_in * run;
        for (int k = 0; k < K; ++k) a_in_k[k].push_back(ai[k]);
      }
    }
    venv.step_chunks(exec.data(), exec.size(), act, cr);
    obs = cr.obs;
  }
  // A_in pooled over k: state s's n x K values, kept state-major.
  for (int s = 0; s < states; ++s)
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < K; ++k) a_in.push_back(a_in_k[k][static_cast<size_t>(s) * n + i]);
  std::printf("within-state share of the variance: %d states x %d chains (seed %llu), V_K from %s\n", states, n,
              a.seed, critics.vk_at_chain_end() ? "the V_k network (authors' recipe)" : "Qhat (recipe v2)");
  std::printf("%-14s %10s %10s %8s\n", "quantity", "sd", "sd within", "share");
  auto row = [&](const char* name, const std::vector<double>& x, int per_state) {
    const auto r = finetune::within_state_share(x, states, per_state);
    std::printf("%-14s %10.4g %10.4g %8.3f\n", name, r.total_sd, r.within_sd, r.share);
  };
  row("Qhat(s,a)", q, n);
  row("delta_K-1", d_last, n);
  row("A_in (all k)", a_in, n * K);
  for (int k = 0; k < K; ++k) row(("A_in k=" + std::to_string(k)).c_str(), a_in_k[k], n);
}

void run_probe(const Args& a) {
  if (!a.csv.empty()) prepare_output_file("--csv", a.csv);  // before the rollout (output_path.h)
  PolicyModel m;
  std::string err;
  if (!checkpoint::read_file(a.checkpoint, &m, &err)) throw std::runtime_error(err);
  finetune::ProbeCritics critics(m);
  auto policy = Policy::create(m, &err);
  if (!policy) throw std::runtime_error(err);
  const int K = policy->ft_denoising_steps(), A = policy->action_size(), O = policy->obs_size();
  const int act = policy->act_steps(), Da = policy->action_dim();
  if (K < 1) throw std::runtime_error(a.checkpoint + ": K_ft = 0, no fine-tuned chain to probe");
  if (a.commit_dim < 0 || a.commit_dim >= Da)
    throw std::invalid_argument("--commit-dim must be in [0, " + std::to_string(Da) + ")");
  if (policy->cond_steps() != 1) throw std::runtime_error("probe: cond_steps != 1 is not supported");
  if (a.within_state > 0) return print_within_state(a, *policy, critics);
  const auto& states = a.states;
  int last = a.shared_latent;
  for (int t : states) last = std::max(last, t);

  models::VecEnv venv(a.task, 1, 1);
  if (venv.obs_dim() != policy->obs_dim() || venv.action_dim() != Da)
    throw std::runtime_error("probe: the checkpoint's dimensions do not match task '" + a.task + "'");
  std::vector<float> obs = venv.reset_all(a.seed);
  SessionOptions so;
  so.seed = a.seed;
  so.deterministic = false;
  so.max_batch = std::max(a.chains, a.shared_chains);
  Session sess(*policy, so);
  std::FILE* csv = a.csv.empty() ? nullptr : std::fopen(a.csv.c_str(), "w");
  if (!a.csv.empty() && !csv) throw std::runtime_error("probe: cannot write " + a.csv);
  if (csv) {
    std::fprintf(csv, "t,chain");
    for (int k = 0; k <= K; ++k) std::fprintf(csv, ",V_%d", k);
    std::fprintf(csv, "\n");
  }
  std::printf("%4s %10s %10s %10s %10s\n", "t", "V(s)", "V_0", "V_K", "V_K-V_0");
  std::vector<float> acts(static_cast<size_t>(a.chains) * A), chain(static_cast<size_t>(a.chains) * (K + 1) * A);
  std::vector<float> on(O);
  models::ChunkResults cr;
  std::vector<float> shared_obs, shared_x0;  // s_T and its first chain's position-0 latent
  for (int t = 0; t <= last; ++t) {
    const bool probe = std::find(states.begin(), states.end(), t) != states.end();
    const int n = probe ? a.chains : 1;
    std::vector<float> obs_rep(static_cast<size_t>(n) * O);
    for (int i = 0; i < n; ++i) std::copy(obs.begin(), obs.begin() + O, obs_rep.begin() + static_cast<size_t>(i) * O);
    if (sess.act_batch(n, obs_rep.data(), acts.data(), chain.data()) != Status::kOk)
      throw std::runtime_error("probe: act_batch failed");
    policy->normalize_obs(1, obs.data(), on.data());
    if (probe) {
      const auto v = critics.read_chains(on.data(), chain.data(), n);
      double v0 = 0, vK = 0;
      for (int i = 0; i < n; ++i) {
        v0 += v[static_cast<size_t>(i) * (K + 1)] / n;
        vK += v[static_cast<size_t>(i) * (K + 1) + K] / n;
        if (csv) {
          std::fprintf(csv, "%d,%d", t, i);
          for (int k = 0; k <= K; ++k) std::fprintf(csv, ",%.6g", v[static_cast<size_t>(i) * (K + 1) + k]);
          std::fprintf(csv, "\n");
        }
      }
      std::printf("%4d %+10.4f %+10.4f %+10.4f %+10.4f\n", t, critics.value(on.data()), v0, vK, vK - v0);
    }
    if (t == a.shared_latent) {  // the shared latent: this decision's first chain at position 0
      shared_obs = on;
      shared_x0.assign(chain.begin(), chain.begin() + A);
    }
    // Advance the episode with the first chain's chunk.
    std::vector<float> exec(acts.begin(), acts.begin() + act * Da);
    venv.step_chunks(exec.data(), exec.size(), act, cr);
    obs = cr.obs;
    if (cr.done[0]) break;
  }
  if (csv) std::fclose(csv);
  if (a.shared_latent >= 0) {
    if (shared_x0.empty())
      throw std::runtime_error("probe: the episode ended before --shared-latent " + std::to_string(a.shared_latent));
    print_shared_latent(a, *policy, sess, critics, shared_obs, shared_x0.data());
  }
}

}  // namespace

void add_probe_command(CLI::App& app) {
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("probe", "Read the saved V_k along sampled denoising chains (paper appendix C)");
  cmd->add_option("--checkpoint", a->checkpoint, ".dia file with DIA critics")->required()->check(CLI::ExistingFile);
  cmd->add_option("--task", a->task, "avoid or lift");
  cmd->add_option("--states", a->states, "decision indices t of the rollout to probe, comma separated")
      ->delimiter(',')
      ->check(non_negative_int());
  cmd->add_option("--chains", a->chains, "chains sampled per state (default 16)")->check(positive_int());
  cmd->add_option("--seed", a->seed, "sampler and reset seed")->check(seed_value());
  cmd->add_option("--csv", a->csv, "also write every chain's V_0..V_K to this CSV");
  cmd->add_option("--shared-latent", a->shared_latent,
                  "decision t at which to draw chains from one shared latent (appendix: V_k reacts as the chain denoises)")
      ->check(non_negative_int());
  cmd->add_option("--shared-chains", a->shared_chains, "chains drawn from the shared latent (default 400)")
      ->check(int_from_to(2, 100000));
  cmd->add_option("--commit-dim", a->commit_dim, "action dimension whose chunk mean splits the groups (default 0, Avoid's x)")
      ->check(non_negative_int());
  cmd->add_option("--within-state", a->within_state,
                  "instead: the share of Qhat's, delta_{K-1}'s and A_in's variance within a state, over this many "
                  "rollout states x --chains chains")
      ->check(positive_int());
  cmd->add_option("--lambda-in", a->lambda_in, "the inner GAE's lambda for --within-state (default 0.95)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->callback([a] { run_probe(*a); });
}

}  // namespace dia::cli
