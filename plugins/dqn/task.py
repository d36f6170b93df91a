"""``train_dqn``: train the DQN on the batched simulator (a run task).

    python -m oslkit +experiment=train_dqn task.episodes=1000

The environment is the run's own (plume source, sensors, actuator, motion, episode limits and
start ranges): :class:`~.env.VectorOSLEnv` on the Session. Checkpoints go to
``task.checkpoint_dir`` (default ``<cache_dir>/dqn/<config hash>``): ``checkpoint.pt`` every
``checkpoint_every`` episodes and at the end, ``episodes-<N>.pt`` at each snapshot count and at
the end, ``curve.csv`` / ``curve.png`` (mean return and success rate per ``curve_every``
episodes) and ``training.json``. A run in a folder that has a ``checkpoint.pt`` of the same
settings continues from it (``task.resume=false``: start over), so a killed run loses at most
one checkpoint interval.
"""

from __future__ import annotations

import csv
import io
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf
from tqdm.auto import tqdm

from oslkit.extras import Dependency, require
from oslkit.recording import atomic_write_text
from oslkit.tasks import Task

from .config import TrainConfig, config_hash

__all__ = ["TrainDQNTask", "trained_on", "write_curve"]

log = logging.getLogger("oslkit.dqn")


def trained_on(session) -> dict[str, Any]:
    """The run settings that define the training environment (hashed, and kept in checkpoints)."""
    cfg = session.cfg

    def plain(key: str) -> Any:
        node = cfg.get(key)
        if node is None:
            return None
        return OmegaConf.to_container(node, resolve=True, enum_to_str=True)

    return {"plume_source": plain("plume_source"), "sensors": plain("sensors"),
            "actuator": plain("actuator"), "motion": plain("motion"), "episode": plain("episode"),
            "dt_s": float(cfg.dt_s)}


def write_curve(rows: list[dict[str, float]], folder: Path, title: str) -> None:
    """curve.csv and curve.png (mean return and success rate per block of episodes)."""
    from .trainer import CURVE_COLUMNS

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(CURVE_COLUMNS))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(folder / "curve.csv", buf.getvalue())
    if not rows:
        return
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [r["episodes"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(x, [r["mean_return"] for r in rows], color="tab:blue")
    ax.set_xlabel("training episodes")
    ax.set_ylabel("mean return", color="tab:blue")
    ax2 = ax.twinx()
    ax2.plot(x, [r["success_rate"] for r in rows], color="tab:green")
    ax2.set_ylabel("success rate", color="tab:green")
    ax2.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    fig.tight_layout()
    tmp = folder / ".curve.png.tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(folder / "curve.png")


class TrainDQNTask(Task):
    Config = TrainConfig
    dependencies = (Dependency("torch", extra="dqn"),)

    def __init__(self, config: TrainConfig) -> None:
        require("torch", by="task=train_dqn", extra="dqn")
        super().__init__(config)

    def run(self, session) -> int:
        from .env import VectorOSLEnv
        from .trainer import Trainer

        c: TrainConfig = self.config
        run = session.run
        seed = run.seed if c.seed is None else c.seed
        env_desc = trained_on(session)
        key = config_hash(c, {**env_desc, "seed": seed})
        folder = Path(c.checkpoint_dir).expanduser() if c.checkpoint_dir else (
            session.cache_dir / "dqn" / f"{c.observation}-{key}")
        folder.mkdir(parents=True, exist_ok=True)
        env = VectorOSLEnv(session, c.n_envs, observation=c.observation, reward=c.reward,
                           seed=seed, flip_augment=c.flip_augment,
                           wind_scale_mps=c.wind_scale_mps, history=c.history)
        trainer = Trainer(env, c, seed=seed, meta={"config_hash": key, "trained_on": env_desc})
        latest = folder / "checkpoint.pt"
        if c.resume and latest.exists():
            trainer.load(latest)
        log.info("training DQN (%s, %d envs, device %s, %d torch threads) for %d episodes "
                 "on %s; checkpoints in %s", env.spec.describe(), c.n_envs, trainer.device,
                 c.threads, c.episodes, env.plume.name, folder)
        if trainer.episodes >= c.episodes:
            log.info("the checkpoint already has %d ≥ %d episodes", trainer.episodes, c.episodes)
        bar = tqdm(total=c.episodes, initial=min(trainer.episodes, c.episodes), unit="episode",
                   desc="train_dqn", disable=None if run.output.progress else True,
                   dynamic_ncols=True)
        next_ckpt = (trainer.episodes // c.checkpoint_every + 1) * c.checkpoint_every
        pending = sorted(s for s in {int(s) for s in c.snapshots} | {c.episodes}
                         if s > trainer.episodes and not (folder / f"episodes-{s}.pt").exists())
        recent: list[np.ndarray] = []

        def on_episodes(tr: Trainer, rows: np.ndarray) -> None:
            nonlocal next_ckpt
            recent.append(rows)
            bar.update(min(tr.episodes, c.episodes) - bar.n)
            last = np.concatenate(recent)[-100:]
            recent[:] = [last]
            bar.set_postfix(success=f"{last[:, 1].mean():.2f}", ret=f"{last[:, 0].mean():.0f}",
                            eps=f"{tr.epsilon:.2f}", refresh=False)
            while pending and tr.episodes >= pending[0]:
                snap = pending.pop(0)
                tr.save(folder / f"episodes-{snap}.pt")
                log.debug("snapshot after %d episodes (%d finished)", snap, tr.episodes)
            if tr.episodes >= next_ckpt:
                tr.save(latest)
                next_ckpt = (tr.episodes // c.checkpoint_every + 1) * c.checkpoint_every
                write_curve(tr.curve(), folder, f"DQN ({env.spec.layout})")

        try:
            result = trainer.train(episodes=c.episodes, on_episodes=on_episodes)
        finally:
            bar.close()
            env.close()  # the run's on_run_end; the platform disconnects
        trainer.save(latest)
        curve = trainer.curve()
        write_curve(curve, folder, f"DQN ({env.spec.layout})")
        summary = {"episodes": trainer.episodes, "env_steps": trainer.env_steps,
                   "gradient_steps": trainer.gradient_steps, "wall_s": round(trainer.wall_s, 3),
                   "this_run": {"episodes": result.episodes, "env_steps": result.env_steps,
                                "wall_s": round(result.wall_s, 3),
                                "env_steps_per_s": round(result.env_steps_per_s, 1)},
                   "config_hash": key, "checkpoint_dir": str(folder),
                   "observation": env.spec.as_dict(), "device": str(trainer.device)}
        atomic_write_text(folder / "training.json", json.dumps(summary, indent=2) + "\n")
        if session.run_dir is not None:
            write_curve(curve, session.run_dir, f"DQN ({env.spec.layout})")
            atomic_write_text(session.run_dir / "training.json",
                              json.dumps(summary, indent=2) + "\n")
            atomic_write_text(session.run_dir / "config.yaml",
                              OmegaConf.to_yaml(session.cfg, resolve=True))
        tail = trainer.episode_table()[-100:]
        log.info("trained %d episodes (%d env steps, %d gradient steps, %.1f s; this run %.0f "
                 "env steps/s); last %d episodes: success %.2f, mean return %.1f; checkpoint %s",
                 trainer.episodes, trainer.env_steps, trainer.gradient_steps, trainer.wall_s,
                 result.env_steps_per_s, len(tail), tail[:, 1].mean() if len(tail) else np.nan,
                 tail[:, 0].mean() if len(tail) else np.nan, latest)
        return 0
