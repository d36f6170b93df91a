"""Progress of a run: a tqdm bar on a terminal, a log line per finished trial elsewhere.

On a terminal the bar (on stderr, after 2 s) counts lockstep steps and shows finished trials and
successes. Where stderr is not a terminal (a log file, CI, ``nohup``) tqdm hides its bar, so the
observer logs one line per finished trial instead — n of N, its outcome, the time so far and an
estimate of the time left — and a long run is never silent. ``output.progress=false`` turns both
off.
"""

from __future__ import annotations

import logging
import time
from typing import Any, Callable, Sequence

from tqdm.auto import tqdm

from .hookspecs import hookimpl
from .records import RunInfo, TrialResult

__all__ = ["ProgressBar", "format_duration"]

log = logging.getLogger("oslkit.progress")


def format_duration(seconds: float) -> str:
    """``42 s``, ``3 min 05 s``, ``1 h 02 min``."""
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s"
    minutes, secs = divmod(int(round(seconds)), 60)
    if minutes < 60:
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


class ProgressBar:
    """Counts lockstep steps of every batch and shows finished trials and successes.

    Args:
        total_steps: the most lockstep steps the run can take (steps per episode × batches):
            the bar's length, and the bound the time-left estimate is made against.
        n_trials: trials in the run.
        enabled: False shows nothing at all.
        clock: seconds, monotonic (a parameter for tests).
    """

    def __init__(self, total_steps: int, n_trials: int, *, enabled: bool = True,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.total_steps, self.n_trials, self.enabled = total_steps, n_trials, enabled
        self._clock = clock
        self._bar: Any = None
        self._log_trials = False
        self._done = self._successes = self._steps = 0
        self._started = self._batch_size = self._batch_steps = 0
        self._t0 = 0.0

    @hookimpl
    def on_run_start(self, run: RunInfo) -> None:
        self._t0 = self._clock()
        self._done = self._successes = self._steps = 0
        self._started = self._batch_size = self._batch_steps = 0
        if not self.enabled:
            return
        # disable=None: tqdm switches itself off when stderr is not a terminal (CI logs)
        self._bar = tqdm(total=self.total_steps, unit="step", desc="trials 0/%d" % self.n_trials,
                         disable=None, delay=2.0, leave=False)
        self._log_trials = bool(self._bar.disable)

    @hookimpl
    def on_episode_start(self, trial_ids: Sequence[int], state: Any) -> None:
        self._started += len(trial_ids)
        self._batch_size = max(self._batch_size, len(trial_ids))
        self._batch_steps = 0

    @hookimpl
    def on_step_end(self, step: int, observation: Any, decision: Any, command: Any, state: Any) -> None:
        self._steps += 1
        self._batch_steps += 1
        if self._bar is not None:
            self._bar.update(1)

    @hookimpl
    def on_episode_end(self, results: Sequence[TrialResult]) -> None:
        self._done += len(results)
        self._successes += sum(r.success for r in results)
        if self._bar is not None:
            self._bar.set_description(f"trials {self._done}/{self.n_trials} "
                                      f"({self._successes} found)", refresh=False)
        if self._log_trials:
            for k, r in enumerate(results):
                self._log_trial(self._done - len(results) + k + 1, r)

    def _log_trial(self, n: int, result: TrialResult) -> None:
        elapsed = self._clock() - self._t0
        log.info("trial %d/%d (trial %d): %s after %.0f s simulated; %d found so far; %s "
                 "elapsed, %s", n, self.n_trials, result.trial, result.outcome.value,
                 result.time_s, self._successes, format_duration(elapsed), self._eta(elapsed))

    def _eta(self, elapsed: float) -> str:
        if self._done >= self.n_trials:
            return "done"
        if self._steps <= 0:
            return "time left unknown"
        # Trials of a batch run in lockstep, so the steps left bound the time left: the rest of
        # this batch and every batch to come at their longest, at the pace so far (batches
        # usually end early, hence "at most").
        size = max(self._batch_size, 1)
        batches = max(-(-self.n_trials // size), 1)
        per_batch = self.total_steps / batches
        later = -(-max(self.n_trials - self._started, 0) // size)
        steps_left = max(per_batch - self._batch_steps, 0) + per_batch * later
        return f"at most {format_duration(elapsed / self._steps * steps_left)} left"

    @hookimpl
    def on_run_end(self, run: RunInfo, results: Sequence[TrialResult], interrupted: bool) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
