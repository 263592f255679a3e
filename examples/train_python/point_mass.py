"""Fine-tune a diffusion policy with DIA on an environment written in Python (numpy only),
through dia.Trainer (libdia_train.so, include/dia_train.h).

The environment: a point mass in the plane, observation (x, y, vx, vy), action a 2-d
acceleration in [-1, 1]; two goals at (-0.5, 0.8) and (0.5, 0.8). Reaching either (within
0.1) ends the episode (terminated) with reward 1; otherwise each step costs the distance to
the nearer goal / 10. Episodes are truncated after 30 steps.

    python3 examples/train_python/point_mass.py BASE.dia [--iterations N] [--n-envs N]
        [--actor-lr LR] [--run-dir DIR] [--check-improvement MARGIN]

BASE.dia is the pre-trained policy to fine-tune (obs_dim 4, action_dim 2, horizon 4). For a
quick look, tests/train_abi's make_toy_policy writes a random-weight one: its actions are a
random function of the observation, so it wanders and rarely reaches a goal (train return
about -2.8). The step cost is dense (the distance to the nearer goal), so even such a base
gets a gradient: at the defaults (15 iterations x 32 envs x 8 decisions, a few seconds) the
train return printed per iteration rises from about -2.8 to about -1.7 over the last
iterations (+0.9 to +1.1 for make_toy_policy seeds 1, 2 and 3), and the deterministic
evaluation of the snapshot improves too. --actor-lr 0 is the control: the
return then stays flat. --check-improvement M exits 1 unless the mean train return of the
last 3 iterations exceeds that of the first 3 by at least M (the ctest
train_abi.ExamplePython).

The loop below is all a user writes: act, step the envs with DPPO's chunk semantics,
observe, update.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import dia

GOALS = np.array([[-0.5, 0.8], [0.5, 0.8]], dtype=np.float64)

CONFIG = """
method: dia
name: point_mass
seed: 11
env_name: point_mass
denoising_steps: 10
ft_denoising_steps: 5
horizon_steps: 4
act_steps: 4
env: {reset_at_iteration: true, best_reward_threshold_for_success: 0.2}
train:
  n_train_itr: %(iterations)d
  n_steps: 8
  n_threads: 1
  n_critic_warmup_itr: 1
  actor_lr: %(actor_lr)g
  critic_lr: 1e-3
  actor_lr_scheduler: {first_cycle_steps: 100, warmup_steps: 1, min_lr: 1e-5}
  critic_lr_scheduler: {first_cycle_steps: 100, warmup_steps: 1, min_lr: 1e-3}
  save_model_freq: 1
  batch_size: 160
  update_epochs: 10
model:
  # Wider exploration and clipping than the paper's robot tasks (and 8 Q and V_k epochs per
  # iteration, so the critics DIA relies on keep up): the toy base is far from
  # good, and a few seconds of training must move it visibly.
  clip_ploss_coef: 0.2
  min_sampling_denoising_std: 0.2
  critic: {mlp_dims: [32, 32, 32]}
dia:
  alpha: 0.5
  q_minibatch_size: 32
  q_update_epochs: 8
  v_inner_update_epochs: 8
  v_inner_minibatch_size: 32
  critic_q: {mlp_dims: [32, 32, 32]}
  critic_v_inner: {mlp_dims: [32, 32, 32], time_dim: 16}
"""


class PointMass:
    """n point masses, stepped one action at a time (numpy, no simulator)."""

    def __init__(self, n: int, seed: int, max_steps: int = 30, dt: float = 0.1):
        self.n, self.max_steps, self.dt = n, max_steps, dt
        self.rng = np.random.default_rng(seed)
        self.state = np.zeros((n, 4))
        self.elapsed = np.zeros(n, dtype=np.int64)

    def obs(self) -> np.ndarray:
        return self.state.astype(np.float32)

    def reset(self, i=None) -> np.ndarray:
        idx = np.arange(self.n) if i is None else np.atleast_1d(i)
        self.state[idx, :2] = self.rng.uniform(-0.1, 0.1, size=(len(idx), 2))
        self.state[idx, 2:] = 0.0
        self.elapsed[idx] = 0
        return self.obs()

    def step_one(self, i: int, action: np.ndarray):
        a = np.clip(action.astype(np.float64), -1.0, 1.0)
        s = self.state[i]
        s[2:] = 0.9 * s[2:] + self.dt * a
        s[:2] += self.dt * s[2:]
        self.elapsed[i] += 1
        d = np.min(np.linalg.norm(GOALS - s[:2], axis=1))
        if d < 0.1:
            return 1.0, True, False
        return -0.1 * d, False, bool(self.elapsed[i] >= self.max_steps)


def step_chunks(env: PointMass, actions: np.ndarray, act_steps: int):
    """DPPO's chunk semantics: the first act_steps actions of each env's chunk in order,
    stopping at the episode's end; rewards summed; an ended env is reset at once."""
    n = env.n
    rewards = np.zeros(n)
    terminated = np.zeros(n, dtype=bool)
    truncated = np.zeros(n, dtype=bool)
    steps = np.zeros(n, dtype=np.int32)
    success = np.full(n, -1, dtype=np.int32)
    final_obs = np.empty((n, 4), dtype=np.float32)
    for i in range(n):
        for k in range(act_steps):
            r, te, tr = env.step_one(i, actions[i, k])
            rewards[i] += r
            steps[i] += 1
            if te and success[i] < 0:
                success[i] = env.elapsed[i]
            if te or tr:
                terminated[i], truncated[i] = te, tr
                break
        final_obs[i] = env.state[i].astype(np.float32)
        if terminated[i] or truncated[i]:
            env.reset(i)
    return rewards, terminated, truncated, env.obs(), final_obs, steps, success


def evaluate(policy: dia.Policy, episodes: int = 8, seed: int = 100) -> float:
    """Mean return of deterministic rollouts of a snapshot (dia.Session, as deployed)."""
    env = PointMass(episodes, seed)
    obs = env.reset()
    session = dia.Session(policy, seed=0, deterministic=True, max_batch=episodes)
    total = np.zeros(episodes)
    alive = np.ones(episodes, dtype=bool)
    for _ in range(env.max_steps):
        chunks = session.act_batch(obs)
        for i in np.flatnonzero(alive):
            for k in range(policy.info.act_steps):
                r, te, tr = env.step_one(i, chunks[i, k])
                total[i] += r
                if te or tr:
                    alive[i] = False
                    break
        obs = env.obs()
        if not alive.any():
            break
    session.close()
    return float(total.mean())


def iteration(trainer: dia.Trainer, env: PointMass) -> dict:
    """One fine-tuning iteration: n_steps decisions on env, then the update."""
    info = trainer.info
    obs = env.reset()  # env.reset_at_iteration: true -> every env starts afresh
    for _ in range(info.n_steps):
        actions = trainer.act(obs)
        r, te, tr, obs, final_obs, steps, success = step_chunks(env, actions, info.act_steps)
        trainer.observe(r, te, tr, obs, final_obs=final_obs, steps_executed=steps, success_step=success)
    return trainer.update()


def train(base, iterations: int = 3, n_envs: int = 8, run_dir=None, quiet: bool = False,
          actor_lr: float = 3e-3):
    """Fine-tunes `base` (a path or a dia.Policy) on PointMass; returns (the metrics rows,
    the final dia.Policy)."""
    config = CONFIG % {"iterations": iterations, "actor_lr": actor_lr}
    trainer = dia.Trainer(config, base, n_envs, run_dir=run_dir)
    env = PointMass(n_envs, seed=0)
    rows = []
    for _ in range(trainer.info.n_train_itr):
        m = iteration(trainer, env)
        rows.append(m)
        if not quiet:
            print(f"itr {m['itr']}: env steps {m['env_steps']}, train return {m['train_return']:.3f}, "
                  f"success {m['train_success']:.2f}, pg loss {m['pg_loss']:.4f}, q loss {m['q_loss']:.4f}")
    policy = trainer.snapshot()
    trainer.close()
    return rows, policy


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", help="pre-trained .dia (obs_dim 4, action_dim 2, horizon 4)")
    ap.add_argument("--iterations", type=int, default=15)
    ap.add_argument("--n-envs", type=int, default=32)
    ap.add_argument("--actor-lr", type=float, default=3e-3, help="0: the no-learning control")
    ap.add_argument("--run-dir", default=None, help="write metrics and checkpoints here")
    ap.add_argument("--check-improvement", type=float, default=None, metavar="MARGIN",
                    help="exit 1 unless the last 3 iterations' mean train return beats the first 3's by MARGIN")
    args = ap.parse_args(argv)
    if args.check_improvement is not None and args.iterations < 6:
        ap.error("--check-improvement needs --iterations >= 6 (first 3 and last 3 must not overlap)")
    before = evaluate(dia.Policy.load(args.base))
    rows, policy = train(args.base, args.iterations, args.n_envs, args.run_dir, actor_lr=args.actor_lr)
    after = evaluate(policy)
    print(f"deterministic eval return: base {before:.3f}, fine-tuned {after:.3f}")
    returns = [m["train_return"] for m in rows]
    k = min(3, len(returns))
    first, last = float(np.mean(returns[:k])), float(np.mean(returns[-k:]))
    print(f"mean train return: first {k} iterations {first:.3f}, last {k} iterations {last:.3f}, "
          f"gain {last - first:+.3f}")
    if args.check_improvement is not None and not last - first >= args.check_improvement:
        print(f"point_mass.py: the train return improved by {last - first:+.3f}, less than "
              f"{args.check_improvement}: no learning shown", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
