"""Run tasks: what a Hydra run does with its composed config (``task=<name>``).

``evaluate`` (the default) runs trials of the configured pipeline. Plugins add tasks such as
training a DQN or building a memory through ``register_tasks``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, ClassVar

from .extras import Dependency
from .interfaces import NoConfig

if TYPE_CHECKING:  # pragma: no cover
    from .session import Session

__all__ = ["Task"]


class Task(ABC):
    """A run task. ``Config`` is its settings dataclass, read from ``cfg.task``."""

    Config: ClassVar[type] = NoConfig
    name: ClassVar[str] = ""
    #: Optional libraries the task needs (as a component's ``dependencies``), checked at startup.
    dependencies: ClassVar[tuple[Dependency, ...]] = ()

    def __init__(self, config: Any) -> None:
        self.config = config

    @abstractmethod
    def run(self, session: "Session") -> int:
        """Do the work; return the process exit status (0 on success)."""
