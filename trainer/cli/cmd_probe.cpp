// `dia probe --checkpoint F [--task T] [--states 0,3,6] [--chains N] [--seed S]`: the
// inner-value probe of the paper's appendix "Probing the inner value over the denoising
// chain". One episode is rolled out with the exploring sampler; at each chosen decision t
// the policy samples --chains chains from s_t and the saved critics read them:
// V_k(s_t, x_{t,k}) for k = 0..K_ft-1 and V_K := Qhat(s_t, a_t). Prints per state V(s),
// V_0, V_K and their difference (means over the chains).
#include <Eigen/Core>
#include <cstdio>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "models/env.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/policy.h"
#include "trainer/cli/commands.h"
#include "trainer/nn/networks.h"

namespace dia::cli {

namespace {
using MatF = nn::Mat<float>;

std::vector<int> parse_list(const std::string& s) {
  std::vector<int> v;
  std::stringstream ss(s);
  std::string cell;
  while (std::getline(ss, cell, ',')) v.push_back(std::stoi(cell));
  return v;
}
}  // namespace

void add_probe_command(CLI::App& app) {
  struct Args {
    std::string checkpoint, task = "avoid", states = "0,3,6,9,12,15,18,21,24", csv;
    int chains = 16;
    unsigned long long seed = 0;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("probe", "Read the saved V_k along sampled denoising chains (paper appendix C)");
  cmd->add_option("--checkpoint", a->checkpoint, ".dia file with DIA critics")->required()->check(CLI::ExistingFile);
  cmd->add_option("--task", a->task, "avoid or lift");
  cmd->add_option("--states", a->states, "decision indices t of the rollout to probe, comma separated");
  cmd->add_option("--chains", a->chains, "chains sampled per state (default 16)")->check(CLI::PositiveNumber);
  cmd->add_option("--seed", a->seed, "sampler and reset seed");
  cmd->add_option("--csv", a->csv, "also write every chain's V_0..V_K to this CSV");
  cmd->callback([a] {
    PolicyModel m;
    std::string err;
    if (!checkpoint::read_file(a->checkpoint, &m, &err)) throw std::runtime_error(err);
    if (!m.critics || !m.critics->inner_value || m.critics->q_heads.empty() || !m.critics->value)
      throw std::runtime_error(a->checkpoint + ": no DIA critics (V, Q heads, V_k) to probe");
    auto policy = Policy::create(m, &err);
    if (!policy) throw std::runtime_error(err);
    const int K = policy->ft_denoising_steps(), A = policy->action_size(), O = policy->obs_size();
    const int act = policy->act_steps(), Da = policy->action_dim();
    auto vk = nn::DiffusionMlp<float>::from_weights(*m.critics->inner_value, A, O, nn::InputOrder::kInnerValue);
    auto value = nn::Mlp<float>::from_weights(*m.critics->value);
    std::vector<nn::Mlp<float>> q;
    for (const auto& h : m.critics->q_heads) q.push_back(nn::Mlp<float>::from_weights(h));
    const auto states = parse_list(a->states);
    int last = 0;
    for (int t : states) last = std::max(last, t);

    models::VecEnv venv(a->task, 1, 1);
    std::vector<float> obs = venv.reset_all(a->seed);
    SessionOptions so;
    so.seed = a->seed;
    so.deterministic = false;
    so.max_batch = a->chains;
    Session sess(*policy, so);
    std::FILE* csv = a->csv.empty() ? nullptr : std::fopen(a->csv.c_str(), "w");
    if (csv) {
      std::fprintf(csv, "t,chain");
      for (int k = 0; k <= K; ++k) std::fprintf(csv, ",V_%d", k);
      std::fprintf(csv, "\n");
    }
    std::printf("%4s %10s %10s %10s %10s\n", "t", "V(s)", "V_0", "V_K", "V_K-V_0");
    std::vector<float> acts(static_cast<size_t>(a->chains) * A), chain(static_cast<size_t>(a->chains) * (K + 1) * A);
    models::ChunkResults cr;
    for (int t = 0; t <= last; ++t) {
      const bool probe = std::find(states.begin(), states.end(), t) != states.end();
      const int n = probe ? a->chains : 1;
      std::vector<float> obs_rep(static_cast<size_t>(n) * O);
      for (int i = 0; i < n; ++i) std::copy(obs.begin(), obs.begin() + O, obs_rep.begin() + static_cast<size_t>(i) * O);
      if (sess.act_batch(n, obs_rep.data(), acts.data(), chain.data()) != Status::kOk)
        throw std::runtime_error("probe: act_batch failed");
      if (probe) {
        std::vector<float> on(static_cast<size_t>(n) * O);
        policy->normalize_obs(n, obs_rep.data(), on.data());
        MatF vo(O, n * K), vx(A, n * K), qx(O + A, n);
        std::vector<int> kk(static_cast<size_t>(n) * K);
        for (int i = 0; i < n; ++i) {
          for (int k = 0; k < K; ++k) {
            const int c = i * K + k;
            std::copy(on.begin() + static_cast<size_t>(i) * O, on.begin() + static_cast<size_t>(i + 1) * O, vo.col(c).data());
            std::copy(chain.begin() + (static_cast<size_t>(i) * (K + 1) + k) * A,
                      chain.begin() + (static_cast<size_t>(i) * (K + 1) + k + 1) * A, vx.col(c).data());
            kk[c] = k;
          }
          std::copy(on.begin() + static_cast<size_t>(i) * O, on.begin() + static_cast<size_t>(i + 1) * O, qx.col(i).data());
          std::copy(chain.begin() + (static_cast<size_t>(i) * (K + 1) + K) * A,
                    chain.begin() + (static_cast<size_t>(i) * (K + 1) + K + 1) * A, qx.col(i).data() + O);
        }
        const MatF v = vk.forward(vx, kk, vo);
        std::vector<double> qhat(n, 0.0);
        for (auto& h : q) {
          const MatF& y = h.forward(qx);
          for (int i = 0; i < n; ++i) qhat[i] += y(0, i) / q.size();
        }
        const MatF vs = value.forward(vo.leftCols(1));
        double v0 = 0, vK = 0;
        for (int i = 0; i < n; ++i) {
          v0 += v(0, i * K) / n;
          vK += qhat[i] / n;
          if (csv) {
            std::fprintf(csv, "%d,%d", t, i);
            for (int k = 0; k < K; ++k) std::fprintf(csv, ",%.6g", v(0, i * K + k));
            std::fprintf(csv, ",%.6g\n", qhat[i]);
          }
        }
        std::printf("%4d %+10.4f %+10.4f %+10.4f %+10.4f\n", t, vs(0, 0), v0, vK, vK - v0);
      }
      // Advance the episode with the first chain's chunk.
      std::vector<float> exec(acts.begin(), acts.begin() + act * Da);
      venv.step_chunks(exec.data(), exec.size(), act, cr);
      obs = cr.obs;
      if (cr.done[0]) break;
    }
    if (csv) std::fclose(csv);
  });
}

}  // namespace dia::cli
