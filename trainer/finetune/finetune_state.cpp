// What a run leaves on disk and reads back: checkpoints (.dia + trainer state), the
// metrics files, and resume.
#include "trainer/finetune/finetuner_impl.h"

namespace dia::finetune {

std::vector<uint8_t> Finetuner::Impl::state_bytes() const {
  TrainerState st;
  st.itr = itr;
  st.env_steps = env_steps;
  st.session_counter = session_counter;
  st.ppo_rng = ppo_rng.state();
  st.q_rng = q_rng.state();
  st.vk_rng = vk_rng.state();
  st.gauss_rng = gauss_rng.state();
  st.scaler = scaler.state();
  st.actor_opt = actor_opt.state();
  st.value_opt = critics->value_opt.state();
  for (const auto& o : critics->q_opt) st.q_opt.push_back(o.state());
  st.has_vk_opt = critics->has_dia;
  if (critics->has_dia) st.vk_opt = critics->vk_opt.state();
  st.actor_sched = actor_sched.state();
  st.critic_sched = critic_sched.state();
  st.has_authors_state = true;
  st.next_action_counter = next_action_counter;
  st.q_sched = q_sched.state();
  st.vk_sched = vk_sched.state();
  st.noise_rng = noise_rng.state();
  st.envs_started = envs_started;
  st.carry_obs_raw = carry_obs_raw;
  st.carry_done = carry_done;
  st.rows = rows;
  st.q_replay.assign(q_replay.begin(), q_replay.end());
  // Without reset_at_iteration the next iteration continues these episodes. None for a
  // trainer on the caller's environments (EnvSource::kExternal).
  if (venv) {
    const std::vector<uint8_t> env = venv->save_state();
    st.env_state.assign(env.begin(), env.end());
  }
  return encode_trainer_state(st);
}

void Finetuner::Impl::save_checkpoint() {
  fs::create_directories(ckpt_dir());
  const std::string tag = std::to_string(itr);
  const std::string dia = (ckpt_dir() / ("policy_" + tag + ".dia")).string();
  checkpoint::write_file_atomic(dia, snapshot());
  write_state_file((ckpt_dir() / ("state_" + tag + ".bin")).string(), state_bytes());  // + checksum
  // The pointer is written last: a crash before it leaves the previous pair in charge.
  write_text_atomic((ckpt_dir() / "latest").string(), tag + "\n");
  last_ckpt = dia;
}

void Finetuner::Impl::write_metrics() const {
  std::string csv = IterationMetrics::csv_header() + "\n", jsonl;
  for (const auto& r : rows) {
    csv += r.csv_row() + "\n";
    jsonl += r.json() + "\n";
  }
  write_text_atomic((fs::path(cfg.logdir) / "metrics.csv").string(), csv);
  write_text_atomic((fs::path(cfg.logdir) / "metrics.jsonl").string(), jsonl);
}

std::unique_ptr<Finetuner> Finetuner::resume(const std::string& run_dir, EnvSource env, int at_iteration) {
  const fs::path dir(run_dir);
  std::ifstream lf(dir / "checkpoint" / "latest");
  std::string tag;
  if (!(lf >> tag)) throw std::runtime_error(run_dir + ": no checkpoint/latest (nothing to resume)");
  if (at_iteration >= 0) {
    tag = std::to_string(at_iteration);
    if (!fs::exists(dir / "checkpoint" / ("state_" + tag + ".bin")))
      throw std::runtime_error(run_dir + ": no checkpoint of iteration " + tag);
  }
  const auto bytes = read_file_bytes((dir / "config.yaml").string());
  const std::string text(bytes.begin(), bytes.end());
  // A run from before dia.recipe existed ran what is now recipe v2 (docs/FINETUNE.md, "DIA:
  // the two recipes"): its config.yaml records every value it used, v2's keys among them.
  std::vector<std::string> legacy;
  {
    auto probe = config::Config::from_string(text, {}, (dir / "config.yaml").string());
    if (!probe.has("dia.recipe") && names_v2_only_keys(probe)) legacy.push_back("dia.recipe=v2");
    // Kitchen runs from before env.robot existed drove the floating gripper.
    if (!probe.has("env.robot") && probe.has("env_name")) {
      const std::string task = probe.get_string("env_name", "");
      if (task.rfind("kitchen", 0) == 0) legacy.push_back("env.robot=gripper");
    }
  }
  auto c = config::Config::from_string(text, legacy, (dir / "config.yaml").string());
  FinetuneConfig cfg = load_finetune_config(c);
  cfg.logdir = run_dir;
  PolicyModel saved;
  std::string err;
  const std::string dia = (dir / "checkpoint" / ("policy_" + tag + ".dia")).string();
  if (!checkpoint::read_file(dia, &saved, &err)) throw std::runtime_error(err);
  if (!saved.critics) throw std::runtime_error(dia + ": has no critics, cannot resume");
  auto impl = std::make_unique<Impl>();
  impl->env_source = env;
  const CriticWeights cw = *saved.critics;
  impl->init(cfg, saved, text, &cw);
  impl->load_state(read_state_file((dir / "checkpoint" / ("state_" + tag + ".bin")).string()));
  impl->phase = impl->itr >= cfg.n_train_itr ? Phase::kDone : Phase::kAct;
  if (std::to_string(impl->itr) != tag) throw std::runtime_error(run_dir + ": state and checkpoint disagree");
  impl->last_ckpt = dia;
  return std::unique_ptr<Finetuner>(new Finetuner(std::move(impl)));
}

void Finetuner::Impl::load_state(const std::vector<uint8_t>& bytes) {
  TrainerState st = decode_trainer_state(bytes);
  // What the format cannot check: that the state belongs to a run of this config.
  if (st.q_opt.size() != critics->q_opt.size()) throw std::runtime_error("trainer state: Q head count differs");
  if (st.envs_started && (st.carry_done.size() != static_cast<size_t>(cfg.n_envs) ||
                          st.carry_obs_raw.size() != static_cast<size_t>(cfg.n_envs) * O))
    throw std::runtime_error("trainer state: carried env observations do not match env.n_envs");
  if (st.q_replay.size() > static_cast<size_t>(cfg.q_replay_iterations))
    throw std::runtime_error("trainer state: more replayed Q iterations than dia.q_replay_iterations");
  for (const auto& q : st.q_replay) {
    const size_t B = static_cast<size_t>(q.n_steps) * q.n_envs;
    if (q.n_envs != cfg.n_envs || q.obs.size() != B * O || q.actions.size() != B * A ||
        q.last_obs.size() != static_cast<size_t>(q.n_envs) * O ||
        (cfg.bootstrap_truncated && q.final_obs.size() != B * O))
      throw std::runtime_error("trainer state: a replayed Q iteration has inconsistent sizes");
  }
  itr = static_cast<int>(st.itr);
  env_steps = st.env_steps;
  session_counter = st.session_counter;
  ppo_rng.set_state(st.ppo_rng);
  q_rng.set_state(st.q_rng);
  vk_rng.set_state(st.vk_rng);
  gauss_rng.set_state(st.gauss_rng);
  scaler.set_state(st.scaler);
  actor_opt.set_state(st.actor_opt);
  critics->value_opt.set_state(st.value_opt);
  for (size_t i = 0; i < st.q_opt.size(); ++i) critics->q_opt[i].set_state(st.q_opt[i]);
  if (st.has_vk_opt) critics->vk_opt.set_state(st.vk_opt);
  actor_sched.set_state(st.actor_sched);
  critic_sched.set_state(st.critic_sched);
  if (st.has_authors_state) {
    next_action_counter = st.next_action_counter;
    q_sched.set_state(st.q_sched);
    vk_sched.set_state(st.vk_sched);
    noise_rng.set_state(st.noise_rng);
  } else if (critics->has_dia && cfg.authors()) {
    throw std::runtime_error("trainer state: written before the authors' DIA recipe existed (DIA_FT3/FT4); "
                             "resume it with dia.recipe: v2 or restart the run");
  }
  envs_started = st.envs_started;
  carry_obs_raw = std::move(st.carry_obs_raw);
  carry_done = std::move(st.carry_done);
  rows = std::move(st.rows);
  q_replay.assign(std::make_move_iterator(st.q_replay.begin()), std::make_move_iterator(st.q_replay.end()));
  // The environments, restored into this run's fresh VecEnv (same task, env count and
  // episode length, from config.yaml). With reset_at_iteration the next rollout resets
  // them anyway; without it, its episodes continue exactly where the saved run was.
  if (envs_started && venv) {
    if (st.env_state.empty())
      throw std::runtime_error("trainer state: the run was trained on the caller's environments through the "
                               "training C ABI (include/dia_train.h), not on a built-in task; resume it with "
                               "dia_trainer_resume");
    try {
      venv->restore_state(reinterpret_cast<const uint8_t*>(st.env_state.data()), st.env_state.size());
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(std::string("trainer state: ") + e.what());
    }
  }
}

}  // namespace dia::finetune
