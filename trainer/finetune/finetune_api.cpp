// The public Finetuner (finetune.h): construction, accessors, the per-decision calls
// with their call-order and input checks, and run() for the built-in environments.
#include "trainer/finetune/finetuner_impl.h"

namespace dia::finetune {

Finetuner::Finetuner(FinetuneConfig cfg, PolicyModel base, std::string config_text, EnvSource env)
    : impl_(std::make_unique<Impl>()) {
  impl_->env_source = env;
  impl_->init(std::move(cfg), std::move(base), std::move(config_text), nullptr);
}
Finetuner::Finetuner(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Finetuner::~Finetuner() = default;

const FinetuneConfig& Finetuner::config() const { return impl_->cfg; }
const std::vector<IterationMetrics>& Finetuner::metrics() const { return impl_->rows; }
int Finetuner::next_iteration() const { return impl_->itr; }
PolicyModel Finetuner::current_model() const { return impl_->snapshot(); }
std::string Finetuner::last_checkpoint() const { return impl_->last_ckpt; }
std::optional<EvalResult> Finetuner::final_eval() const { return impl_->final_eval; }

bool Finetuner::failed() const { return impl_->failed; }
const Dimensions& Finetuner::dims() const { return impl_->model.dims; }
uint64_t Finetuner::env_reset_seed() const { return env_seed(impl_->cfg.seed, impl_->itr); }
Finetuner::Phase Finetuner::phase() const { return impl_->phase; }
int Finetuner::decision() const { return impl_->phase == Phase::kUpdate ? impl_->cfg.n_steps : impl_->ro.t; }

namespace {
const char* phase_call(Finetuner::Phase p) {
  switch (p) {
    case Finetuner::Phase::kAct: return "act";
    case Finetuner::Phase::kObserve: return "observe";
    case Finetuner::Phase::kUpdate: return "update";
    case Finetuner::Phase::kDone: return "nothing (the run is complete: train.n_train_itr iterations)";
  }
  return "?";
}
// The first non-finite value of a[n] as "row r, value j", or "" if all are finite.
std::string first_non_finite(const float* a, size_t n, int row) {
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(a[i])) return "env " + std::to_string(i / row) + ", value " + std::to_string(i % row) + " is " + format_real(a[i]);
  return "";
}
}  // namespace

void Finetuner::Impl::require(Phase want, const char* call) const {
  if (failed) throw TrainerFailedError(std::string(call) + ": the trainer failed earlier (" + failed_message + ")");
  if (phase != want)
    throw CallOrderError(std::string(call) + " was called, but the trainer expects " + phase_call(phase) +
                         " (iteration " + std::to_string(itr) + ", decision " + std::to_string(ro.t) + " of " +
                         std::to_string(cfg.n_steps) + ")");
}

void Finetuner::Impl::fail(const char* call, const std::exception* e) {
  failed = true;
  failed_message = std::string(call) + " failed half-way" + (e ? std::string(": ") + e->what() : std::string());
}

void Finetuner::act(const float* obs_raw, float* actions_raw) {
  Impl& s = *impl_;
  s.require(Phase::kAct, "act");
  const std::string bad = first_non_finite(obs_raw, static_cast<size_t>(s.cfg.n_envs) * s.O, s.O);
  if (!bad.empty()) throw std::invalid_argument("act: observation of " + bad);
  try {
    s.act_decision(obs_raw, actions_raw);
  } catch (const std::exception& e) {
    s.fail("act", &e);
    throw;
  }
}

void Finetuner::observe(const ChunkOutcome& o) {
  Impl& s = *impl_;
  s.require(Phase::kObserve, "observe");
  const int N = s.cfg.n_envs;
  if (!o.reward || !o.terminated || !o.truncated || !o.next_obs)
    throw std::invalid_argument("observe: rewards, terminated, truncated and next_obs are required");
  for (int e = 0; e < N; ++e) {
    if (!std::isfinite(o.reward[e]))
      throw std::invalid_argument("observe: the reward of env " + std::to_string(e) + " is " + format_real(o.reward[e]));
    if (o.steps_executed && (o.steps_executed[e] < 1 || o.steps_executed[e] > s.act_steps))
      throw std::invalid_argument("observe: steps_executed of env " + std::to_string(e) + " is " +
                                  std::to_string(o.steps_executed[e]) + ", must be in [1, act_steps = " +
                                  std::to_string(s.act_steps) + "]");
    if (o.success_step && o.success_step[e] < -1)
      throw std::invalid_argument("observe: success_step of env " + std::to_string(e) + " is " +
                                  std::to_string(o.success_step[e]) + " (-1 = no success, else >= 0)");
  }
  std::string bad = first_non_finite(o.next_obs, static_cast<size_t>(N) * s.O, s.O);
  if (!bad.empty()) throw std::invalid_argument("observe: next_obs of " + bad);
  if (o.final_obs) {
    bad = first_non_finite(o.final_obs, static_cast<size_t>(N) * s.O, s.O);
    if (!bad.empty()) throw std::invalid_argument("observe: final_obs of " + bad);
  } else if (s.cfg.bootstrap_truncated) {
    for (int e = 0; e < N; ++e)
      if (o.truncated[e])
        throw std::invalid_argument("observe: env " + std::to_string(e) +
                                    " was truncated and train.bootstrap_truncated is on: final_obs is required");
  }
  try {
    s.observe_decision(o);
  } catch (const std::exception& e) {
    s.fail("observe", &e);
    throw;
  }
}

IterationMetrics Finetuner::update() {
  Impl& s = *impl_;
  s.require(Phase::kUpdate, "update");
  IterationMetrics m;
  try {
    m = s.update_iteration();
  } catch (const std::exception& e) {
    s.fail("update", &e);
    throw;
  }
  s.commit_iteration(m);
  s.write_outputs();  // an I/O error leaves the iteration in; the next write catches up
  return m;
}

void Finetuner::save_policy(const std::string& path) const {
  if (impl_->failed) throw TrainerFailedError("save: the trainer failed earlier (" + impl_->failed_message + ")");
  checkpoint::write_file_atomic(path, impl_->snapshot());
}

void Finetuner::run(const FinetuneOptions& opt) {
  Impl& s = *impl_;
  if (!s.venv) throw std::logic_error("Finetuner::run needs the built-in environments (EnvSource::kBuiltin)");
  if (s.failed) throw TrainerFailedError("the trainer failed earlier: " + s.failed_message);
  if (s.phase != Phase::kAct && s.phase != Phase::kDone)
    throw CallOrderError("Finetuner::run: an iteration is half-way through act()/observe()");
  if (!opt.dump_dir.empty() && !(s.critics->has_dia && s.cfg.authors()))
    throw std::invalid_argument("FinetuneOptions::dump_dir: only DIA's authors' recipe writes a dump");
  fs::create_directories(s.cfg.logdir);
  write_text_atomic((fs::path(s.cfg.logdir) / "config.yaml").string(), s.config_text);
  const bool tty = isatty(fileno(stderr));
  s.on_stage = opt.on_stage;
  s.dump_dir = opt.dump_dir;
  const auto t_run = Clock::now();
  int done_here = 0;
  while (s.itr < s.cfg.n_train_itr) {
    if (opt.stop_after >= 0 && done_here >= opt.stop_after) return;
    IterationMetrics m;
    try {
      m = s.iterate();
    } catch (...) {
      s.failed = true;
      s.failed_message = "an iteration failed half-way";
      throw;
    }
    s.commit_iteration(m);
    ++done_here;
    s.write_outputs();
    if (opt.on_iteration) opt.on_iteration(m);
    if (opt.progress) {
      const double per = seconds_since(t_run) / done_here;
      const double eta = per * (s.cfg.n_train_itr - s.itr);
      char line[256];
      std::snprintf(line, sizeof line,
                    "[%3d/%d] env steps %lld | return %.2f | success %.2f | kl %.2g | %.1f s/itr | ETA %dm%02ds",
                    s.itr, s.cfg.n_train_itr, m.env_steps, m.train_return, m.train_success, m.approx_kl, per,
                    static_cast<int>(eta) / 60, static_cast<int>(eta) % 60);
      std::fprintf(stderr, tty ? "\r%s\033[K" : "%s\n", line);
      std::fflush(stderr);
    }
  }
  if (opt.progress && tty) std::fprintf(stderr, "\n");
  if (s.cfg.val_freq > 0) {
    // The final policy's deterministic evaluation (the iteration rows evaluate the policy
    // entering each iteration).
    const auto r = s.evaluate_now();
    std::ostringstream js;
    js << "{\"itr\": " << s.itr << ", \"episodes\": " << r.episodes << ", \"mean_return\": " << json_real(r.mean_return)
       << ", \"sd_return\": " << json_real(r.sd_return) << ", \"success_rate\": " << json_real(r.success_rate)
       << ", \"mean_time_to_first_success\": " << json_real(r.mean_time_to_first_success) << "}\n";
    write_text_atomic((fs::path(s.cfg.logdir) / "final_eval.json").string(), js.str());
    s.final_eval = r;
    if (opt.progress)
      std::fprintf(stderr, "dia finetune: final deterministic eval: return %.3f, success %.3f (%d episodes)\n",
                   r.mean_return, r.success_rate, r.episodes);
  }
  if (opt.plot) {
    std::string err;
    const auto csv = (fs::path(s.cfg.logdir) / "metrics.csv").string();
    if (!plot_learning_curve(csv, (fs::path(s.cfg.logdir) / "learning_curve.png").string(), s.cfg.name, &err))
      std::fprintf(stderr, "dia: warning: %s\n", err.c_str());
    if (s.critics->has_dia &&
        !plot_critic_health(csv, (fs::path(s.cfg.logdir) / "critics.png").string(), s.cfg.name, &err))
      std::fprintf(stderr, "dia: warning: %s\n", err.c_str());
  }
}

}  // namespace dia::finetune
