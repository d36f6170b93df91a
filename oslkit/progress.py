"""Progress of a run: a tqdm bar on a terminal, a log line per finished trial elsewhere.

On a terminal the bar (on stderr, after 2 s) counts lockstep steps and shows finished trials,
successes and an estimate of the time left. Where stderr is not a terminal (a log file, CI,
``nohup``) tqdm hides its bar, so the observer logs one line per finished trial instead — n of
N, its outcome, the time so far, an estimate of the time left from the trials finished so far
and the upper bound — and a long run is never silent. ``output.progress=false`` turns both off.

Two figures for the time left, because neither alone is useful:

* **at most** — every step left at its longest (the rest of this batch and every batch to come
  run to the time limit) at the mean pace so far. A bound while that pace holds, but episodes
  usually end long before the limit, so it can be thirty times the real figure.
* **the estimate** (``~``) — the steps until the running batch's last robot ends, from the
  step counts of the trials finished so far (:func:`batch_steps_left`), at the pace of the
  latest steps; then every batch to come at the duration of the batches finished so far
  (during the first, of the first as estimated).
"""

from __future__ import annotations

import bisect
import logging
import math
import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
from tqdm.auto import tqdm

from .hookspecs import hookimpl
from .records import RunInfo, TrialResult

__all__ = ["Estimate", "ProgressBar", "batch_steps_left", "expected_max", "format_duration"]

log = logging.getLogger("oslkit.progress")

#: the latest steps whose mean time is the pace of the running batch: a few decision periods
#: (an LLM that decides every 2nd step makes every other step slow), few enough to follow the
#: pace down as robots end and each step has fewer to move
PACE_WINDOW_STEPS = 10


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


def expected_max(values: Sequence[float], m: int) -> float:
    """The expected largest of ``m`` draws (with replacement) from ``values``, exactly:
    with v₁ ≤ … ≤ vₙ, P(max ≤ vⱼ) = (j/n)^m, so E[max] = Σ vⱼ ((j/n)^m − ((j−1)/n)^m)."""
    v = np.sort(np.asarray(values, dtype=float))
    if m <= 0 or not len(v):
        raise ValueError(f"expected_max needs values and m ≥ 1 (got {len(v)} values, m={m})")
    cdf = (np.arange(len(v) + 1) / len(v)) ** m
    return float(np.dot(v, np.diff(cdf)))


def batch_steps_left(k: int, running: int, ended: int, lengths: Sequence[int],
                     max_steps: int) -> tuple[float, str]:
    """Expected lockstep steps until the last running robot of a batch ends, and what that
    rests on (``"finished trials"``, ``"this batch's rate"`` or ``"the time limit"``).

    Args:
        k: steps the batch has taken; its ``running`` robots have each lasted k steps.
        ended: robots of this batch that have ended (all within k steps).
        lengths: step counts of every trial finished so far, this batch's and earlier ones'.
        max_steps: the time limit in steps (no episode is longer).

    A batch runs until its last robot ends, so its steps left are the largest of the running
    robots' remaining steps. Three cases, best information first:

    1. Finished trials that lasted longer than k steps (earlier batches') are what the running
       robots' lengths look like given that they have lasted k: the expected largest of
       ``running`` draws from them (:func:`expected_max`), less k.
    2. Otherwise (the first batch: every trial finished so far lasted at most k steps) the
       lengths beyond k are not observed at all, and any estimate extrapolates. The simplest:
       robots go on ending at the rate they have so far (``ended`` in k steps), so the
       ``running`` ones need ``running · k / ended`` more steps. Replayed on recorded runs it
       came within 0.5–2× of the truth for the main LLM job (10 robots, at a steady pace),
       and high, up to 8×, early in runs of 100 robots whose steps get cheaper as robots end
       (infotaxis, a 20 s run).
    3. No robot of the batch has ended yet: nothing to go on but the time limit.

    Never beyond the time limit.
    """
    if running <= 0:
        return 0.0, "finished trials"
    bound = float(max(max_steps - k, 0))
    longer = [n for n in lengths if n > k]
    if longer:
        return min(expected_max(longer, running) - k, bound), "finished trials"
    if ended > 0:
        return min(running * k / ended, bound), "this batch's rate"
    return bound, "the time limit"


@dataclass(frozen=True)
class Estimate:
    """The time left, two ways (seconds); ``basis`` says what the estimate rests on."""

    expected_s: float
    at_most_s: float
    basis: str
    finished: int

    def describe(self) -> str:
        """``~1 min 40 s left (estimate from 4 finished trials), at most 36 min 52 s left``."""
        trials = f"{self.finished} finished trial{'s' if self.finished != 1 else ''}"
        source = {"finished trials": f"from {trials}",
                  "this batch's rate": f"from {trials}, the others ending at the same rate",
                  "the time limit": "at the time limit: no trial of this batch has ended yet",
                  }[self.basis]
        return (f"~{format_duration(self.expected_s)} left (estimate {source}), "
                f"at most {format_duration(self.at_most_s)} left")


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
        self._reset_counts()

    def _reset_counts(self) -> None:
        self._done = self._successes = self._steps = 0
        self._started = self._batch_size = self._batch_steps = 0
        #: robots of the running batch, and how many of them have ended
        self._batch_n = self._batch_ended = 0
        self._t0 = self._batch_t0 = self._last_tick = 0.0
        #: step counts of the finished trials, kept sorted (the estimate reads those above k)
        self._lengths: list[int] = []
        #: wall seconds of each batch that has finished
        self._batch_times: list[float] = []
        #: seconds of each of the latest steps
        self._recent: deque[float] = deque(maxlen=PACE_WINDOW_STEPS)

    @hookimpl
    def on_run_start(self, run: RunInfo) -> None:
        self._reset_counts()
        self._t0 = self._last_tick = self._clock()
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
        self._batch_n, self._batch_ended, self._batch_steps = len(trial_ids), 0, 0
        # a batch's first step is timed from here: the reset between batches is not a step
        self._batch_t0 = self._last_tick = self._clock()

    @hookimpl
    def on_step_end(self, step: int, observation: Any, decision: Any, command: Any, state: Any) -> None:
        now = self._clock()
        self._recent.append(now - self._last_tick)
        self._last_tick = now
        self._steps += 1
        self._batch_steps += 1
        if self._bar is not None:
            self._bar.update(1)

    @hookimpl
    def on_episode_end(self, results: Sequence[TrialResult]) -> None:
        if not results:
            return
        self._done += len(results)
        self._successes += sum(r.success for r in results)
        for r in results:
            bisect.insort(self._lengths, int(r.steps))
        self._batch_ended += len(results)
        if self._batch_ended >= self._batch_n:
            self._batch_times.append(self._clock() - self._batch_t0)
        elapsed = self._clock() - self._t0
        estimate = self.estimate(elapsed)
        if self._bar is not None:
            left = f", ~{format_duration(estimate.expected_s)} left" if estimate else ""
            self._bar.set_description(f"trials {self._done}/{self.n_trials} "
                                      f"({self._successes} found){left}", refresh=False)
        if self._log_trials:
            eta = estimate.describe() if estimate else self._eta(elapsed)
            for k, r in enumerate(results):
                self._log_trial(self._done - len(results) + k + 1, r, elapsed, eta)

    def _log_trial(self, n: int, result: TrialResult, elapsed: float, eta: str) -> None:
        log.info("trial %d/%d (trial %d): %s after %.0f s simulated; %d found so far; %s "
                 "elapsed, %s", n, self.n_trials, result.trial, result.outcome.value,
                 result.time_s, self._successes, format_duration(elapsed), eta)

    def _eta(self, elapsed: float) -> str:
        """What to say where there is no estimate: done, or unknown (no step yet)."""
        return "done" if self._done >= self.n_trials else "time left unknown"

    # ----------------------------------------------------------------- the time left
    def _per_batch_steps(self) -> float:
        """The time limit in steps: every batch's steps at their longest."""
        return self.total_steps / self._batches()

    def _batches(self) -> int:
        return max(-(-self.n_trials // max(self._batch_size, 1)), 1)

    def _later_batches(self) -> int:
        """Batches not started yet."""
        return -(-max(self.n_trials - self._started, 0) // max(self._batch_size, 1))

    def _at_most_s(self, elapsed: float) -> float:
        # Trials of a batch run in lockstep, so the steps left bound the time left: the rest of
        # this batch and every batch to come at their longest, at the pace so far (batches
        # usually end early, hence "at most").
        per_batch = self._per_batch_steps()
        steps_left = max(per_batch - self._batch_steps, 0) + per_batch * self._later_batches()
        return elapsed / self._steps * steps_left

    def estimate(self, elapsed: float) -> Estimate | None:
        """The time left after ``elapsed`` seconds; None when the run is done or no step has
        been timed yet (nothing to estimate from)."""
        if self._done >= self.n_trials or self._steps <= 0:
            return None
        at_most = self._at_most_s(elapsed)
        running = self._batch_n - self._batch_ended
        # only the lengths above k count: cut them off the sorted list (a run of thousands of
        # trials estimates at every trial's end)
        longer = self._lengths[bisect.bisect_right(self._lengths, self._batch_steps):]
        steps, basis = batch_steps_left(self._batch_steps, running, self._batch_ended, longer,
                                        round(self._per_batch_steps()))
        # The running batch at the pace of its latest steps: a step's cost grows with the
        # robots still in it, and those to come will have no more robots than the latest had,
        # so if anything this is high. (Taking the cost as proportional to the robots instead
        # came out up to 5x low on the LLM job, whose batched call costs much at any size.)
        now_s = steps * sum(self._recent) / len(self._recent)
        # Every batch to come starts full again: at the duration of the batches finished so
        # far, or, during the first, of this one as estimated.
        per_batch_s = (sum(self._batch_times) / len(self._batch_times) if self._batch_times
                       else (self._clock() - self._batch_t0) + now_s)
        expected = now_s + per_batch_s * self._later_batches()
        return Estimate(expected_s=min(expected, at_most) if math.isfinite(at_most) else expected,
                        at_most_s=at_most, basis=basis, finished=self._done)

    @hookimpl
    def on_run_end(self, run: RunInfo, results: Sequence[TrialResult], interrupted: bool) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
