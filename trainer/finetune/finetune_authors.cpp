// DIA's critics and inner advantages in the authors' recipe (docs/FINETUNE.md, "DIA: the
// two recipes"; SPEC 6 revised): after the outer GAE, the Q ensemble regresses one-step TD
// targets on this iteration's transitions and its target heads are copied; V_k regresses
// the new target Q at every chain position k = 0..K_ft (the executed chunk included); the
// inner GAE runs on V_k alone; A = A_out + alpha c A_in with numpy's population sd in c.
#include "trainer/config/network_config.h"
#include "trainer/finetune/finetuner_impl.h"

namespace dia::finetune {

// The executed chunk a_t = x_K of every decision, after the final clip the sampler applies
// to the actions it returns (so a and the sampled a' are alike).
static void executed_chunks(const RolloutBuffer& buf, const std::optional<float>& final_clip,
                            std::vector<float>& out) {
  const int B = buf.B(), A = buf.A, K = buf.K;
  out.resize(static_cast<size_t>(B) * A);
  for (int b = 0; b < B; ++b) {
    const float* x = buf.chain(b, K);
    for (int i = 0; i < A; ++i) {
      float v = x[i];
      if (final_clip) v = std::clamp(v, -*final_clip, *final_clip);
      out[static_cast<size_t>(b) * A + i] = v;
    }
  }
}

void Finetuner::Impl::update_q_authors(IterationMetrics& m) {
  const RolloutBuffer& buf = cur.buf;
  const int B = buf.B();
  executed_chunks(buf, model.ddpm.final_action_clip_value, cur.actions_norm);
  for (auto& o : critics->q_opt) o.set_lr(q_sched.lr());
  // a' ~ pi(. | s_{t+1}): the exploring sampler of the actor as it entered this update
  // (made with the rollout's; finetune_rollout.cpp), on its own noise stream.
  if (!ro.next_sess) throw std::logic_error("update_q_authors: no a' sampler (the rollout did not run)");
  Session& sess = *ro.next_sess;
  const NextActionSampler sample = [&](const float* obs, int n, float* actions) {
    const char* msg = nullptr;
    if (sess.act_batch_normalized(static_cast<size_t>(n), obs, actions, nullptr, &msg) != Status::kOk)
      throw NonFiniteError("sampling a' failed at iteration " + std::to_string(itr) + ": " + (msg ? msg : "?"));
  };
  TdBatch d;
  d.n = B;
  d.obs = buf.obs.data();
  d.actions = cur.actions_norm.data();
  d.next_obs = buf.final_obs.data();  // s_{t+1}, the pre-reset observation where an episode ended
  d.rewards = buf.rewards.data();     // raw: the authors' Q does not see the running scaler
  d.terminated = buf.terminated.data();
  d.gamma = cfg.gamma;
  d.reward_factor = cfg.q_scale_reward_factor;
  TdOptions o;
  o.epochs = cfg.q_update_epochs;
  o.minibatch = cfg.q_minibatch_size;
  o.tau = cfg.q_tau;
  if (!dump_dir.empty()) cur.q_targets_before = critics->to_weights().q_target_heads;
  m.q_loss = update_q_td(*critics, d, o, sample, q_rng, itr, ws.td, dump_dir.empty() ? nullptr : &cur.td_trace);
  next_action_counter = sess.counter();
  ro.next_sess.reset();
  ro.policy.reset();
  // SPEC 6.1's health check on the Q that V_k is about to fit: does it track R_t?
  critics->q_of(buf.obs.data(), cur.actions_norm.data(), B, true, cur.qhat);
  const QHealth health = q_health(cur.qhat, cur.outer.returns);
  m.q_return_corr = health.return_corr;
  m.q_sd_ratio = health.sd_ratio;
}

// V_k's inputs at all K_ft + 1 positions of every chain, and its targets: the target Q at the
// executed chunk (cur.qhat, computed after the copy), the same for every position.
void Finetuner::Impl::update_vk_authors(IterationMetrics& m) {
  const RolloutBuffer& buf = cur.buf;
  const int B = buf.B(), P = vk_positions;
  cur.vk_obs.resize(O, static_cast<Eigen::Index>(B) * P);
  cur.vk_x.resize(A, static_cast<Eigen::Index>(B) * P);
  cur.vk_k.resize(static_cast<size_t>(B) * P);
  cur.vk_targets.resize(static_cast<size_t>(B) * P);
  for (int b = 0; b < B; ++b)
    for (int k = 0; k < P; ++k) {
      const int c = b * P + k;
      gather_obs(buf, b, cur.vk_obs.col(c).data());
      // Position K is the executed chunk, as Q saw it.
      const float* x = k == K ? cur.actions_norm.data() + static_cast<size_t>(b) * A : buf.chain(b, k);
      std::copy_n(x, A, cur.vk_x.col(c).data());
      cur.vk_k[c] = k;
      cur.vk_targets[c] = cur.qhat[b];
    }
  critics->vk_opt.set_lr(vk_sched.lr());
  VkData d;
  d.n_decisions = B;
  d.positions = P;
  d.obs = &cur.vk_obs;
  d.x = &cur.vk_x;
  d.targets = &cur.vk_targets;
  VkOptions vo;
  vo.epochs = cfg.vk_update_epochs;
  vo.minibatch = std::min(cfg.vk_minibatch_size, B);
  vo.authors = true;
  ws.vk_inds.resize(static_cast<size_t>(B));
  std::iota(ws.vk_inds.begin(), ws.vk_inds.end(), 0);  // a fresh permutation every epoch
  m.vk_loss = update_inner_value(*critics, d, vo, ws.vk_inds, vk_rng, itr, ws.vk);
}

void Finetuner::Impl::inner_advantages_authors(IterationMetrics& m) {
  const RolloutBuffer& buf = cur.buf;
  const int B = buf.B(), P = vk_positions;
  critics->vk_of(cur.vk_obs, cur.vk_x, cur.vk_k, cur.vk_vals);  // the V_k just fitted
  cur.chain_values.resize(static_cast<size_t>(B) * (K + 1));
  for (int b = 0; b < B; ++b)
    for (int k = 0; k <= K; ++k)
      cur.chain_values[static_cast<size_t>(b) * (K + 1) + k] = cur.vk_vals[static_cast<size_t>(b) * P + k];
  if (cfg.inner_deltas == InnerDeltas::kGaussian) {
    inner_gae_gaussian_into(B, K, cfg.lambda_in, gauss_rng, cur.a_in);
  } else {
    inner_gae_into(cur.chain_values, B, K, cfg.lambda_in, cur.a_in);
  }
  const std::vector<float>& a_out = cur.outer.advantages;
  double c = cfg.scale_match ? scale_match_authors(a_out, cur.a_in) : 1.0;
  m.adv_in_std = sample_sd(cur.a_in);
  m.adv_in_out_corr = inner_outer_correlation(a_out, cur.a_in);
  if (cfg.inner_deltas == InnerDeltas::kNoise) {
    // The authors' control: c A_in replaced by independent noise of the same sd.
    same_sd_noise_into(cur.a_in.size(), c * population_sd(cur.a_in), noise_rng, cur.noise);
    combine_advantages_into(a_out, cur.noise, K, cfg.alpha, 1.0, cur.adv);
  } else {
    combine_advantages_into(a_out, cur.a_in, K, cfg.alpha, c, cur.adv);
  }
  m.c_b = c;
  for (float a : cur.adv)
    if (!finite(a)) throw NonFiniteError("non-finite advantage at iteration " + std::to_string(itr));
  if (!dump_dir.empty()) dump_iteration();
}

// docs/FINETUNE.md, "The update's dump": each array a raw float32 file, manifest.txt listing
// name and length, then the scalars.
void Finetuner::Impl::dump_iteration() const {
  const fs::path dir = fs::path(dump_dir) / ("itr_" + std::to_string(itr));
  fs::create_directories(dir);
  std::ostringstream manifest;
  manifest.precision(17);
  auto put = [&](const std::string& name, const std::vector<float>& v) {
    std::ofstream f(dir / (name + ".f32"), std::ios::binary);
    f.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(float)));
    if (!f) throw std::runtime_error("cannot write " + (dir / (name + ".f32")).string());
    manifest << "array " << name << " " << v.size() << "\n";
  };
  auto bytes = [](const std::vector<uint8_t>& v) { return std::vector<float>(v.begin(), v.end()); };
  // A network's parameters as arrays <name>.layers.<i>.{weight,bias}, <name>.norms.<j>.{weight,
  // bias} and scalars <name>.{residual,activation,n_layers,n_norms,norm_eps} (activation by
  // its config name, e.g. Tanh).
  auto put_mlp = [&](const std::string& name, const MlpWeights& w) {
    for (size_t i = 0; i < w.layers.size(); ++i) {
      put(name + ".layers." + std::to_string(i) + ".weight", w.layers[i].weight);
      put(name + ".layers." + std::to_string(i) + ".bias", w.layers[i].bias);
      manifest << "scalar " << name << ".layers." << i << ".in " << w.layers[i].in << "\n";
    }
    for (size_t j = 0; j < w.layer_norms.size(); ++j) {
      put(name + ".norms." + std::to_string(j) + ".weight", w.layer_norms[j].weight);
      put(name + ".norms." + std::to_string(j) + ".bias", w.layer_norms[j].bias);
      manifest << "scalar " << name << ".norms." << j << ".eps " << w.layer_norms[j].eps << "\n";
    }
    manifest << "scalar " << name << ".residual " << (w.residual_style ? 1 : 0) << "\nscalar " << name
             << ".n_layers " << w.layers.size() << "\nscalar " << name << ".n_norms " << w.layer_norms.size()
             << "\nname " << name << ".activation " << config::activation_name(w.activation) << "\n";
  };
  const RolloutBuffer& buf = cur.buf;
  put("rewards", buf.rewards);
  put("terminated", bytes(buf.terminated));
  put("outer_advantages", cur.outer.advantages);
  put("returns", cur.outer.returns);
  for (size_t e = 0; e < cur.td_trace.targets.size(); ++e) {
    put("q_next_" + std::to_string(e), cur.td_trace.q_next[e]);
    put("q_targets_" + std::to_string(e), cur.td_trace.targets[e]);
  }
  put("qhat", cur.qhat);
  put("vk_targets", cur.vk_targets);
  put("vk_values", cur.vk_vals);
  put("a_in", cur.a_in);
  if (cfg.inner_deltas == InnerDeltas::kNoise) put("noise", cur.noise);
  put("advantages", cur.adv);
  // What the oracle evaluates the networks on: the inputs, a' of every epoch, and the
  // critics' weights (the target heads before the Q update, which its targets read; after
  // it, the copied heads of qhat and V_k's targets; V_k after its fit).
  put("obs", buf.obs);
  put("next_obs", buf.final_obs);
  put("actions", cur.actions_norm);
  put("chains", buf.chains);
  for (size_t e = 0; e < cur.td_trace.next_actions.size(); ++e)
    put("next_actions_" + std::to_string(e), cur.td_trace.next_actions[e]);
  const CriticWeights after = critics->to_weights();
  for (size_t h = 0; h < cur.q_targets_before.size(); ++h) {
    put_mlp("q_target_before_" + std::to_string(h), cur.q_targets_before[h]);
    put_mlp("q_target_after_" + std::to_string(h), after.q_target_heads[h]);
  }
  const DiffusionMlpWeights& vk = *after.inner_value;
  put_mlp("vk", vk.mlp);
  put("vk.time_fc1.weight", vk.time_fc1.weight);
  put("vk.time_fc1.bias", vk.time_fc1.bias);
  put("vk.time_fc2.weight", vk.time_fc2.weight);
  put("vk.time_fc2.bias", vk.time_fc2.bias);
  manifest << "scalar vk.time_dim " << vk.time_dim << "\nscalar heads " << cur.q_targets_before.size()
           << "\nscalar aggregation_min " << (critics->aggregation == QAggregation::kMin ? 1 : 0) << "\n";
  manifest << "scalar B " << buf.B() << "\nscalar K " << K << "\nscalar positions " << vk_positions
           << "\nscalar epochs " << cur.td_trace.targets.size() << "\nscalar gamma " << cfg.gamma
           << "\nscalar reward_factor " << cfg.q_scale_reward_factor << "\nscalar alpha " << cfg.alpha
           << "\nscalar lambda_in " << cfg.lambda_in << "\nscalar c " << pending.c_b
           << "\nscalar noise " << (cfg.inner_deltas == InnerDeltas::kNoise ? 1 : 0) << "\n";
  std::ofstream(dir / "manifest.txt") << manifest.str();
}

}  // namespace dia::finetune
