"""A progress bar observer (tqdm on stderr; shown only on a terminal, after 2 s)."""

from __future__ import annotations

from typing import Any, Sequence

from tqdm.auto import tqdm

from .hookspecs import hookimpl
from .records import RunInfo, TrialResult

__all__ = ["ProgressBar"]


class ProgressBar:
    """Counts lockstep steps of every batch and shows finished trials and successes."""

    def __init__(self, total_steps: int, n_trials: int, *, enabled: bool = True) -> None:
        self.total_steps, self.n_trials, self.enabled = total_steps, n_trials, enabled
        self._bar: Any = None
        self._done = self._successes = 0

    @hookimpl
    def on_run_start(self, run: RunInfo) -> None:
        # disable=None: tqdm switches itself off when stderr is not a terminal (CI logs)
        self._bar = tqdm(total=self.total_steps, unit="step", desc="trials 0/%d" % self.n_trials,
                         disable=None if self.enabled else True, delay=2.0, leave=False)

    @hookimpl
    def on_step_end(self, step: int, observation: Any, decision: Any, command: Any, state: Any) -> None:
        if self._bar is not None:
            self._bar.update(1)

    @hookimpl
    def on_episode_end(self, results: Sequence[TrialResult]) -> None:
        self._done += len(results)
        self._successes += sum(r.success for r in results)
        if self._bar is not None:
            self._bar.set_description(f"trials {self._done}/{self.n_trials} "
                                      f"({self._successes} found)", refresh=False)

    @hookimpl
    def on_run_end(self, run: RunInfo, results: Sequence[TrialResult], interrupted: bool) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
