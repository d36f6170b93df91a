"""The DQN baseline (paper Sec. 4.3): a batched RL environment on a Session's components
(:class:`VectorOSLEnv`, the public RL interface), the paper's network, reward and training
loop (:class:`Trainer`), the ``dqn`` policy and the ``train_dqn`` task. See ``docs/dqn.md``.

Loading this package (as the entry points do for every run) imports neither torch nor the
environment: the policy and the task import them when they are built, and the names below that
need them (:class:`QNetwork`, :class:`Trainer`, :class:`VectorOSLEnv`, …) are imported on
first access.
"""

from __future__ import annotations

import importlib
from typing import Any

from oslkit import hookimpl

from .checkpoint import CheckpointError, FORMAT_VERSION, load_checkpoint, save_checkpoint
from .config import TrainConfig
from .observation import LAYOUTS, ObservationBuilder, ObservationSpec
from .policy import DQNPolicy, DQNPolicyConfig
from .reward import RewardConfig, reward_eq6
from .task import TrainDQNTask

__all__ = ["CheckpointError", "DQNPolicy", "DQNPolicyConfig", "FORMAT_VERSION", "LAYOUTS",
           "ObservationBuilder", "ObservationSpec", "QNetwork", "RewardConfig", "TrainConfig",
           "TrainDQNTask", "TrainResult", "Trainer", "VectorOSLEnv", "load_checkpoint",
           "reward_eq6", "save_checkpoint"]

#: public names imported on first access (they import torch, or the whole session machinery)
_LAZY = {"QNetwork": ".network", "TrainResult": ".trainer", "Trainer": ".trainer",
         "VectorOSLEnv": ".env"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@hookimpl
def register_policies(register):
    register("dqn", DQNPolicy)


@hookimpl
def register_tasks(register):
    register("train_dqn", TrainDQNTask)
