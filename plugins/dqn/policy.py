"""``dqn``: a trained Deep Q-Network as an oslkit policy (paper Sec. 4.3's baseline).

The checkpoint fixes the observation (layout, map bounds, scales; see :mod:`.observation`), so
the policy builds exactly the vectors the network was trained on from the run's Observation,
on whatever map it runs (the flipped map included). It acts greedily (``epsilon``: 0) in the
COMPASS action set: left, down, right, up.

Choose the checkpoint with ``policy.checkpoint=FILE``, or let the policy find (and with
``train_if_missing=true`` first train) the one of ``train_experiment`` + ``train_overrides``
after ``episodes`` training episodes, under ``<cache_dir>/dqn/<key>/episodes-<N>.pt``.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, List, Optional

import numpy as np

from oslkit.errors import ConfigError
from oslkit.extras import Dependency, require
from oslkit.interfaces import BuildContext, Policy
from oslkit.types import COMPASS, Decision, Encoded, Observation, Retrieved

from .checkpoint import (FORMAT_VERSION, CheckpointError, check_compatible, load_checkpoint,
                         save_checkpoint)
from .observation import LAYOUTS, ObservationBuilder, ObservationSpec

__all__ = ["DQNPolicy", "DQNPolicyConfig", "cached_checkpoint_dir", "write_untrained_checkpoint"]

log = logging.getLogger("oslkit.dqn")


@dataclass
class DQNPolicyConfig:
    #: a checkpoint file; null: the cached snapshot of ``train_experiment`` after ``episodes``
    checkpoint: Optional[str] = None
    #: with checkpoint null: the snapshot after this many training episodes
    episodes: int = 1000
    #: with checkpoint null: when the snapshot is missing, train it first (in a child process:
    #: ``python -m oslkit +experiment=<train_experiment> task.episodes=<episodes> …``)
    train_if_missing: bool = False
    train_experiment: str = "train_dqn"
    #: further overrides of that training run (they change the cache key)
    train_overrides: List[str] = field(default_factory=list)
    #: refuse a checkpoint trained on another observation layout (null: take the checkpoint's)
    observation: Optional[str] = None
    #: ε-greedy at evaluation (0: greedy)
    epsilon: float = 0.0
    device: str = "cpu"
    #: torch's CPU threads
    threads: int = 1

    def __post_init__(self) -> None:
        if self.observation is not None and self.observation not in LAYOUTS:
            raise ValueError(f"observation={self.observation!r} is unknown; choose one of: "
                             f"{', '.join(LAYOUTS)} (or null: the checkpoint's)")
        if not 0 <= self.epsilon <= 1:
            raise ValueError(f"epsilon must be in [0, 1]; got {self.epsilon}")
        if self.episodes < 1 or self.threads < 1:
            raise ValueError("episodes and threads must be ≥ 1")


def cached_checkpoint_dir(cache_dir: Path, train_experiment: str,
                          train_overrides: list[str]) -> Path:
    """Where ``train_if_missing`` trains: keyed by the training experiment and overrides."""
    blob = json.dumps([FORMAT_VERSION, train_experiment, list(train_overrides)]).encode()
    return Path(cache_dir).expanduser() / "dqn" / (
        f"{train_experiment}-{hashlib.sha256(blob).hexdigest()[:12]}")


def train_snapshot(folder: Path, episodes: int, config: DQNPolicyConfig, cache_dir: Path) -> Path:
    """The snapshot ``folder/episodes-<N>.pt``, trained first (resuming the folder's run) when
    missing. A lock makes concurrent runs wait for one training instead of racing."""
    path = folder / f"episodes-{episodes}.pt"
    if path.exists():
        return path
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ".train.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if path.exists():
            return path
        log_dir = folder / f"train-log-{episodes}"
        argv = [sys.executable, "-m", "oslkit", f"+experiment={config.train_experiment}",
                f"task.episodes={episodes}", f"task.checkpoint_dir={folder}",
                f"cache_dir={cache_dir}", f"hydra.run.dir={log_dir}", "output.progress=false",
                *config.train_overrides]
        log.info("no DQN snapshot after %d episodes in %s yet: training it (%s); log in %s",
                 episodes, folder, " ".join(argv[3:]), log_dir)
        done = subprocess.run(argv, capture_output=True, text=True)
        if done.returncode != 0 or not path.exists():
            tail = (done.stderr or done.stdout).strip().splitlines()[-5:]
            raise ConfigError(f"training the DQN snapshot {path} failed (exit {done.returncode}): "
                              + " | ".join(tail) + f" — command: {' '.join(argv[1:])}")
    return path


class DQNPolicy(Policy):
    """Greedy (or ε-greedy) actions of a trained Q-network, in the COMPASS action set."""

    Config = DQNPolicyConfig
    action_set = COMPASS
    dependencies = (Dependency("torch", extra="dqn"),)

    def __init__(self, config: DQNPolicyConfig, context: BuildContext) -> None:
        super().__init__(config, context)
        torch = require("torch", by="policy=dqn", extra="dqn")
        from .network import QNetwork, resolve_device

        if config.checkpoint:
            path = Path(config.checkpoint).expanduser()
        else:
            folder = cached_checkpoint_dir(context.cache_dir, config.train_experiment,
                                           config.train_overrides)
            path = folder / f"episodes-{config.episodes}.pt"
            if config.train_if_missing:
                path = train_snapshot(folder, config.episodes, config, context.cache_dir)
            elif not path.exists():
                raise ConfigError(
                    f"policy=dqn: no checkpoint given (policy.checkpoint=FILE) and no snapshot "
                    f"after {config.episodes} episodes in {folder}; set "
                    f"policy.train_if_missing=true to train it")
        torch.set_num_threads(config.threads)
        self.device = resolve_device(config.device)
        data = load_checkpoint(path, map_location=self.device)
        self.spec = check_compatible(data, path, layout=config.observation)
        net = data["network"]
        self.network = QNetwork(self.spec.dim, COMPASS.n, net["hidden"]).to(self.device)
        try:
            self.network.load_state_dict(data["online"])
        except RuntimeError as exc:
            raise CheckpointError(f"DQN checkpoint {path}: its weights do not fit its network "
                                  f"description ({str(exc).splitlines()[0]})") from None
        self.network.eval()
        self.path = path
        self.trained_episodes = int(data.get("counters", {}).get("episodes", 0))
        self.trained_on = data.get("trained_on", {})
        self.rng = context.rng
        self.builder = ObservationBuilder(self.spec, 0)
        log.info("dqn policy: %s (%d training episodes, observation %s)", path,
                 self.trained_episodes, self.spec.describe())

    def reset(self, batch_size: int) -> None:
        self.builder.reset(batch_size)

    def decide(self, obs: Observation, encoded: Encoded, retrieved: Retrieved) -> Decision:
        import torch  # imported when the policy was built

        ids = obs.agent_ids
        x = self.builder.build(obs, ids)
        with torch.no_grad():
            q = self.network(torch.from_numpy(x).to(self.device)).cpu().numpy()
        actions = q.argmax(axis=1).astype(np.int64)
        if self.config.epsilon > 0:
            explore = self.rng.random(len(ids)) < self.config.epsilon
            actions = np.where(explore, self.rng.integers(0, COMPASS.n, len(ids)), actions)
        self.builder.record_actions(ids, actions)
        return Decision(actions, COMPASS, info={"q_max": q.max(axis=1).astype(np.float64)})

    @classmethod
    def contract_example(cls, workdir: Path) -> dict[str, Any]:
        """An untrained network's checkpoint (the contract tests the plumbing)."""
        path = Path(workdir) / "untrained.pt"
        spec = ObservationSpec("egocentric", 0.0, 200.0, -110.0, 110.0, 8.0)
        write_untrained_checkpoint(path, spec)
        return {"checkpoint": str(path)}


def write_untrained_checkpoint(path: Path, spec: ObservationSpec,
                               hidden: tuple[int, ...] = (128, 128), seed: int = 0,
                               **extra: Any) -> Path:
    """A checkpoint holding a freshly initialised network (tests, examples)."""
    torch = require("torch", by="writing a DQN checkpoint", extra="dqn")
    from .network import QNetwork

    torch.manual_seed(seed)
    net = QNetwork(spec.dim, COMPASS.n, hidden)
    payload = {"observation": spec.as_dict(),
               "action_set": {"name": COMPASS.name, "labels": list(COMPASS.labels)},
               "network": {"obs_dim": spec.dim, "n_actions": COMPASS.n, "hidden": list(hidden)},
               "online": net.state_dict(), "counters": {"episodes": 0}}
    payload.update(extra)
    save_checkpoint(Path(path), payload)
    return Path(path)
