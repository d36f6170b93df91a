"""What a run produces: per-trial results and the run description handed to observers."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .types import Outcome, SearchArea

__all__ = ["RunInfo", "TrialResult"]


@dataclass(eq=False, slots=True)  # not frozen: a frozen __init__ costs ~3× more per trial
class TrialResult:
    """One finished episode.

    Attributes:
        trial: trial number (0-based) within the run.
        outcome: why it ended (success, timeout, out_of_bounds, aborted).
        steps: decision steps taken; ``time_s = steps · dt_s``.
        distance_m: distance travelled.
        straight_line_m: straight-line distance from the start to the source.
        trajectory: (steps + 1, 2) positions in map units, start first.
        columns: per-step records (each (steps + 1,)): the row of step k holds what was sensed
            and decided at step k; the last row holds the final position only.
        counters: per-trial event counts (e.g. decoder fallbacks of an LLM policy).
        decisions: how many times the policy decided for this robot (``steps`` when it decides
            every step; fewer with ``episode.decision_period_steps`` > 1).
        reason: why an aborted (or geofenced) trial ended, in a sentence; empty otherwise.

    Treat it as read-only: observers receive the same object.
    """

    trial: int
    outcome: Outcome
    steps: int
    time_s: float
    distance_m: float
    straight_line_m: float
    start: np.ndarray
    final: np.ndarray
    trajectory: np.ndarray
    columns: Mapping[str, np.ndarray] = field(default_factory=dict)
    counters: Mapping[str, int] = field(default_factory=dict)
    decisions: int = 0
    reason: str = ""

    @property
    def success(self) -> bool:
        return self.outcome == Outcome.SUCCESS

    @property
    def path_efficiency(self) -> float | None:
        """Straight-line start-to-source distance over distance travelled (1 = a straight line),
        for a trial that found the source; None for one that did not, where the ratio means
        nothing (a robot that left the map after 0.3 m would score 4.7)."""
        if not self.success or self.distance_m <= 0:
            return None
        return self.straight_line_m / self.distance_m


@dataclass(frozen=True)
class RunInfo:
    """A run as observers see it.

    Attributes:
        config: the resolved run config. run_dir: its output folder (None: none).
        area: the map. n_trials: the trials an evaluation runs (0 in an RL environment, whose
            episodes are open-ended).
        components: the run's built components by slot (``policy``, ``sensors.chemical``, …;
            an RL environment has no policy, encoder or retriever of the run's).
        mode: ``"evaluation"`` (:meth:`oslkit.session.Session.run_trials`) or
            ``"environment"`` (an RL environment drives the robots with an agent's actions).
    """

    config: Any
    run_dir: Path | None
    area: SearchArea
    n_trials: int
    components: Mapping[str, Any] = field(default_factory=dict)
    mode: str = "evaluation"
