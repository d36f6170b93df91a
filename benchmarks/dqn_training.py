"""DQN training throughput: oslkit's trainer against stable-baselines3 DQN on oslkit's
Gymnasium interface, in one run, on one core.

* **ours**: :class:`oslkit_plugins.dqn.trainer.Trainer` on
  :class:`oslkit_plugins.dqn.env.VectorOSLEnv` (``--n-envs`` episodes in lockstep, numpy across
  them, one batched forward pass per step, gradient steps on batches from a numpy replay
  buffer).
* **SB3**: ``stable_baselines3.DQN("MlpPolicy", …)`` on :class:`oslkit_plugins.dqn.gym.OSLEnv`,
  the way an SB3 user runs DQN: one Gymnasium env (``--sb3-envs 1``), which SB3 wraps in its
  ``Monitor`` and ``DummyVecEnv``; ``--sb3-envs N`` steps N ``OSLEnv`` in a ``DummyVecEnv``
  (each its own Session: N plume copies in memory).

Equalised, from :class:`~oslkit_plugins.dqn.config.TrainConfig` (the ``train_dqn`` defaults):
the network (2 × 128 ReLU, 4 outputs), γ, Adam and its learning rate, batch size, buffer size,
learning starts, the replay ratio (transitions collected per gradient step: ours n_envs /
gradient_steps = 64 / 4 = 16; SB3 ``train_freq`` and ``gradient_steps`` chosen to give the same
16), the target network copied every 500 gradient steps (SB3: every 500 × 16 env steps, hard
copy, ``tau=1``), Huber loss, gradient-norm clip 10, time-limit ends treated as terminal (SB3
``handle_timeout_termination=False``), and the ε schedule: ours decays ε per finished episode,
ε = max(0.01, 0.995^episodes); SB3 is given the same function of its own episode count (its
``exploration_schedule`` reads a callback's episode counter). SB3 draws ε once per vector step
for all its envs (one env by default: the same thing). The observation ("absolute",
(x, y, u, v, c)), reward (Eq. 6), episodes and plume are the same: OSLEnv is VectorOSLEnv with
one row. torch uses one thread for both, BLAS/OpenMP one thread, the process is pinned to one
CPU.

What is measured:

* env-steps/s (transitions collected per second of training, gradient steps included) and
  gradient updates/s, for both, over the same window: the first ``--window`` transitions of a
  fresh training run (learning starts included, identical ε schedule), in wall-clock and in
  this process's CPU time (a shared machine makes wall time noisy); the ratio ours / SB3;
* the same without gradient steps (``--collect-window`` transitions, learning never starts):
  acting, stepping the simulator and storing transitions — the part the two do differently;
  the gradient steps are the same torch computation in both (SB3 acts at random before its
  learning starts, ours still evaluates the network for the greedy share of ε: to our cost);
* ours: the wall time of ``--episodes`` (1000) training episodes, measured (the window is its
  beginning); SB3's is extrapolated from its window rate and the number of transitions our run
  needed for those episodes (the first to finish of 64 in parallel lean short, and the window
  rate includes the update-free start: both favour SB3), unless ``--sb3-episodes N`` trains SB3
  for N episodes and measures it (N = 1000 takes about 10 minutes).

Usage::

    python benchmarks/dqn_training.py                       # 34–39 s on the quiet 2-core VM
    python benchmarks/dqn_training.py --sb3-episodes 1000   # SB3's 1000 episodes measured too
    python benchmarks/dqn_training.py --window 50000 --episodes 3000
"""

from __future__ import annotations

import os

# One core, one thread: set before numpy and torch are imported (pools are sized at import).
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
             "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from loop_throughput import pin  # noqa: E402  (the same CPU pinning as the loop benchmark)
import machine  # noqa: E402  (the machine line printed with the figures)


@dataclass
class Span:
    """Counts and times of one stretch of training."""

    episodes: int
    env_steps: int
    gradient_steps: int
    wall_s: float
    cpu_s: float

    def rate(self, count: str, clock: str = "wall_s") -> float:
        t = getattr(self, clock)
        return getattr(self, count) / t if t > 0 else float("nan")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--episodes", type=int, default=1000,
                   help="training episodes of our trainer (its wall time is measured)")
    p.add_argument("--window", type=int, default=20_000,
                   help="transitions of the common window over which both rates are measured")
    p.add_argument("--n-envs", type=int, default=64, help="our environments in lockstep")
    p.add_argument("--sb3-envs", type=int, default=1,
                   help="OSLEnv instances in SB3's DummyVecEnv (1: SB3's usual single env)")
    p.add_argument("--sb3-episodes", type=int, default=0,
                   help="also train SB3 until this many episodes and measure the time (0: "
                        "extrapolate)")
    p.add_argument("--collect-window", type=int, default=10_000,
                   help="transitions of a second, collection-only measurement (acting, "
                        "stepping, storing; no gradient steps) for both; 0: skip it")
    p.add_argument("--override", action="append", default=[], metavar="KEY=VALUE",
                   help="a Hydra override of the environment for both (repeatable)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cpu", type=int, default=None,
                   help="pin to this CPU (default: the least busy one; -1: do not pin)")
    p.add_argument("--cache-dir", default=None,
                   help="plume frame cache (default: a temporary folder, removed at exit)")
    return p.parse_args(argv)


def _timed(fn: Any) -> tuple[Any, float, float]:
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def replay_ratio(config: Any, n_envs: int) -> int:
    """Transitions collected per gradient step of our trainer (n_envs / gradient_steps)."""
    if config.gradient_steps < 1 or n_envs % config.gradient_steps:
        raise SystemExit(f"--n-envs {n_envs} must be a multiple of gradient_steps "
                         f"({config.gradient_steps}) for an integer replay ratio")
    return n_envs // config.gradient_steps


def run_ours(args: argparse.Namespace, overrides: list[str], config: Any, window: int,
             episodes: int = 0) -> tuple[Span, Span | None, int]:
    """(the first ``window`` transitions, the whole run to ``episodes`` (0: none), the
    transitions of its first ``episodes`` finished episodes) of our trainer."""
    from oslkit_plugins.dqn.env import VectorOSLEnv
    from oslkit_plugins.dqn.trainer import Trainer

    env = VectorOSLEnv.from_overrides(overrides, args.n_envs, observation=config.observation,
                                      reward=config.reward, seed=args.seed)
    try:
        env.reset()  # builds and loads everything before the clock starts
        trainer = Trainer(env, config, seed=args.seed)
        r1, w1, c1 = _timed(lambda: trainer.train(env_steps=window))
        first = Span(r1.episodes, r1.env_steps, r1.gradient_steps, w1, c1)
        if not episodes:
            return first, None, 0
        print(f"ours: window done in {w1:.1f} s; training to {episodes} episodes …",
              file=sys.stderr, flush=True)
        r2, w2, c2 = _timed(lambda: trainer.train(episodes=episodes))
        whole = Span(r2.total_episodes, r2.total_env_steps, r2.total_gradient_steps,
                     w1 + w2, c1 + c2)
        lengths = trainer.episode_table()[:episodes, 2]  # column "length"
    finally:
        env.close()
    return first, whole, int(lengths.sum())


def sb3_kwargs(config: Any, ratio: int, sb3_envs: int) -> dict[str, Any]:
    """SB3 DQN arguments equal to our TrainConfig, for ``sb3_envs`` envs per vector step."""
    from torch import nn

    if not config.huber or config.double_dqn:
        raise SystemExit("SB3's DQN uses Huber loss without double-DQN targets: benchmark "
                         "with huber=true, double_dqn=false")
    g = math.gcd(sb3_envs, ratio)
    # train_freq vector steps of sb3_envs transitions, then gradient_steps updates: the ratio
    train_freq, gradient_steps = ratio // g, sb3_envs // g
    return dict(
        learning_rate=config.learning_rate, buffer_size=config.buffer_size,
        learning_starts=config.learning_starts, batch_size=config.batch_size, tau=1.0,
        gamma=config.gamma, train_freq=(train_freq, "step"), gradient_steps=gradient_steps,
        target_update_interval=config.target_update_every * ratio,
        max_grad_norm=config.max_grad_norm,
        replay_buffer_kwargs={"handle_timeout_termination": not config.timeout_is_terminal},
        policy_kwargs={"net_arch": [int(h) for h in config.hidden], "activation_fn": nn.ReLU},
    )


def run_sb3(args: argparse.Namespace, overrides: list[str], config: Any, ratio: int,
            window: int, episodes: int = 0) -> tuple[Span, Span | None, dict[str, Any]]:
    """(the first ``window`` transitions, the run to ``episodes`` (0: none), the DQN
    arguments) of SB3."""
    import numpy as np
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from oslkit_plugins.dqn.gym import OSLEnv

    class Episodes(BaseCallback):
        """Counts finished episodes; ε is our schedule of that count; stops at ``stop_at``."""

        def __init__(self) -> None:
            super().__init__()
            self.count = 0
            self.stop_at: int | None = None

        def _on_step(self) -> bool:
            self.count += int(np.count_nonzero(self.locals["dones"]))
            return self.stop_at is None or self.count < self.stop_at

        def epsilon(self, _progress_remaining: float) -> float:
            return max(config.epsilon_min,
                       config.epsilon_start * config.epsilon_decay ** self.count)

    kwargs = sb3_kwargs(config, ratio, args.sb3_envs)
    envs = DummyVecEnv([lambda: Monitor(OSLEnv(overrides, observation=config.observation,
                                               reward=config.reward))
                        for _ in range(args.sb3_envs)])
    try:
        model = DQN("MlpPolicy", envs, seed=args.seed, device="cpu", verbose=0, **kwargs)
        counter = Episodes()
        model.exploration_schedule = counter.epsilon  # our ε(episodes), not SB3's linear one
        updates = [0]  # counted by the optimizer's (public) step hook

        def _count(*_: Any) -> None:
            updates[0] += 1

        model.policy.optimizer.register_step_post_hook(_count)
        _, w1, c1 = _timed(lambda: model.learn(total_timesteps=window, callback=counter))
        first = Span(counter.count, model.num_timesteps, updates[0], w1, c1)
        whole = None
        if episodes:
            print(f"SB3: window done in {w1:.1f} s; training to {episodes} episodes …",
                  file=sys.stderr, flush=True)
            counter.stop_at = episodes
            _, w2, c2 = _timed(lambda: model.learn(total_timesteps=10**12, callback=counter,
                                                   reset_num_timesteps=False))
            whole = Span(counter.count, model.num_timesteps, updates[0], w1 + w2, c1 + c2)
    finally:
        envs.close()
    return first, whole, kwargs


def _fmt(x: float) -> str:
    return "n/a" if not math.isfinite(x) else (f"{x:,.0f}" if x >= 100 else f"{x:,.1f}")


def _minutes(seconds: float) -> str:
    return f"{seconds:,.0f} s ({seconds / 60:.1f} min)"


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    started = machine.describe()  # before the run: its load is the other jobs', not ours
    pinned = pin(args.cpu)
    import numpy as np
    import stable_baselines3
    import torch

    from oslkit_plugins.dqn.config import TrainConfig

    torch.set_num_threads(1)
    config = TrainConfig(n_envs=args.n_envs, episodes=args.episodes, threads=1, device="cpu")
    ratio = replay_ratio(config, args.n_envs)
    with tempfile.TemporaryDirectory(prefix="oslkit-bench-") as tmp:
        overrides = [f"cache_dir={args.cache_dir or tmp}", "output.progress=false",
                     *args.override]
        print(f"ours: {args.n_envs} envs in lockstep …", file=sys.stderr, flush=True)
        ours_w, ours_all, target_steps = run_ours(args, overrides, config, args.window,
                                                  args.episodes)
        print(f"SB3: DQN on {args.sb3_envs} OSLEnv …", file=sys.stderr, flush=True)
        sb3_w, sb3_all, kwargs = run_sb3(args, overrides, config, ratio, args.window,
                                         args.sb3_episodes)
        collect = None
        if args.collect_window:
            print("collection only (no gradient steps) …", file=sys.stderr, flush=True)
            no_learning = dataclasses.replace(config, learning_starts=10**12)
            collect = (run_ours(args, overrides, no_learning, args.collect_window)[0],
                       run_sb3(args, overrides, no_learning, ratio, args.collect_window)[0])

    steps_per_episode = target_steps / args.episodes
    sb3_1000 = (sb3_all.wall_s if sb3_all is not None and sb3_all.episodes >= args.episodes
                else target_steps / sb3_w.rate("env_steps"))
    sb3_how = ("measured" if sb3_all is not None and sb3_all.episodes >= args.episodes
               else f"extrapolated: the {target_steps:,} transitions of our first "
                    f"{args.episodes} episodes at its window rate")
    # the trainer stops after the batched step in which the count reached --episodes
    ours_1000 = ours_all.wall_s

    print(f"# DQN training, ours vs stable-baselines3 {stable_baselines3.__version__} DQN; "
          f"overrides: {' '.join(args.override) or '(defaults)'}")
    print(f"# Python {platform.python_version()}, torch {torch.__version__}, numpy "
          f"{np.__version__}, {platform.machine()}, {os.cpu_count()} CPUs, {pinned}, "
          f"1 torch thread")
    print(f"# machine: {started}; at the end: {machine.load()}")
    print(f"# settings: hidden {list(config.hidden)} ReLU, gamma {config.gamma}, lr "
          f"{config.learning_rate}, batch {config.batch_size}, buffer {config.buffer_size:,}, "
          f"learning starts {config.learning_starts}, 1 gradient step per {ratio} transitions "
          f"(ours: {args.n_envs} envs x {config.gradient_steps} steps; SB3: {args.sb3_envs} "
          f"env(s), train_freq {kwargs['train_freq'][0]}, gradient_steps "
          f"{kwargs['gradient_steps']}), target copy every {config.target_update_every} updates, "
          f"Huber, clip {config.max_grad_norm}, "
          f"eps = max({config.epsilon_min}, {config.epsilon_decay}^episodes)")
    print(f"# window: the first {args.window:,} transitions of training (ours "
          f"{ours_w.env_steps:,}, {ours_w.episodes} episodes; SB3 {sb3_w.env_steps:,}, "
          f"{sb3_w.episodes} episodes)")
    print()
    print(f"| | ours ({args.n_envs} envs, Trainer) | SB3 DQN ({args.sb3_envs} OSLEnv) "
          f"| ours / SB3 |")
    print("|---|---:|---:|---:|")
    for label, count, clock in (("env-steps/s, wall clock", "env_steps", "wall_s"),
                                ("env-steps/s, CPU time", "env_steps", "cpu_s"),
                                ("gradient updates/s, wall clock", "gradient_steps", "wall_s"),
                                ("gradient updates/s, CPU time", "gradient_steps", "cpu_s")):
        a, b = ours_w.rate(count, clock), sb3_w.rate(count, clock)
        print(f"| {label} | {_fmt(a)} | {_fmt(b)} | **{a / b:.1f}x** |")
    if collect is not None:
        for label, clock in (("env-steps/s without gradient steps, wall clock", "wall_s"),
                             ("env-steps/s without gradient steps, CPU time", "cpu_s")):
            a, b = collect[0].rate("env_steps", clock), collect[1].rate("env_steps", clock)
            print(f"| {label} | {_fmt(a)} | {_fmt(b)} | {a / b:.1f}x |")
    print(f"| wall time, {args.episodes} training episodes | {_minutes(ours_1000)} (measured) | "
          f"{_minutes(sb3_1000)} ({sb3_how}) | {sb3_1000 / ours_1000:.1f}x less time |")
    print()
    print(f"ours over the whole run: {ours_all.episodes} episodes ({steps_per_episode:.0f} "
          f"steps per episode), {ours_all.env_steps:,} transitions, {ours_all.gradient_steps:,} "
          f"gradient updates in {ours_all.wall_s:.1f} s: "
          f"{_fmt(ours_all.rate('env_steps'))} env-steps/s, "
          f"{_fmt(ours_all.rate('gradient_steps'))} updates/s (CPU time: "
          f"{_fmt(ours_all.rate('env_steps', 'cpu_s'))}, "
          f"{_fmt(ours_all.rate('gradient_steps', 'cpu_s'))})")
    if sb3_all is not None:
        print(f"SB3 over its run: {sb3_all.episodes} episodes, {sb3_all.env_steps:,} "
              f"transitions, {sb3_all.gradient_steps:,} gradient updates in "
              f"{sb3_all.wall_s:.1f} s: {_fmt(sb3_all.rate('env_steps'))} env-steps/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
