"""Progress where no bar can be shown: one log line per finished trial, with an estimate of the
time left from the trials finished so far and the upper bound; on a terminal, the bar."""

from __future__ import annotations

import io
import logging

import numpy as np
import pytest

from oslkit import progress
from oslkit.progress import ProgressBar, batch_steps_left, expected_max, format_duration
from oslkit.records import TrialResult
from oslkit.types import Outcome


def _result(trial: int, outcome: Outcome = Outcome.SUCCESS, steps: int = 3) -> TrialResult:
    path = np.zeros((2, 2))
    return TrialResult(trial=trial, outcome=outcome, steps=steps, time_s=float(steps),
                       distance_m=1.0, straight_line_m=1.0, start=path[0], final=path[1],
                       trajectory=path)


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_format_duration():
    assert [format_duration(s) for s in (4.2, 65, 3725)] == ["4 s", "1 min 05 s", "1 h 02 min"]


def test_without_a_terminal_each_finished_trial_is_logged_with_time_left(caplog):
    # pytest captures stderr, so tqdm hides its bar exactly as in a log file or CI
    clock = _Clock()
    bar = ProgressBar(total_steps=2 * 100, n_trials=4, clock=clock)  # 2 batches of 2, ≤ 100 steps
    caplog.set_level(logging.INFO, logger="oslkit.progress")
    bar.on_run_start(run=None)
    bar.on_episode_start(trial_ids=[0, 1], state=None)
    for step in range(10):
        clock.now += 1.0  # 1 s a step
        bar.on_step_end(step=step, observation=None, decision=None, command=None, state=None)
    bar.on_episode_end(results=[_result(0)])
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1
    # at most 90 steps left in this batch and 100 in the next, at 1 s a step
    assert "trial 1/4 (trial 0): success" in lines[0] and "1 found so far" in lines[0]
    assert "10 s elapsed" in lines[0] and "at most 3 min 10 s left" in lines[0]
    bar.on_episode_end(results=[_result(1, Outcome.OUT_OF_BOUNDS)])
    bar.on_episode_start(trial_ids=[2, 3], state=None)
    clock.now += 5.0
    bar.on_step_end(step=0, observation=None, decision=None, command=None, state=None)
    bar.on_episode_end(results=[_result(2), _result(3, Outcome.TIMEOUT)])
    lines = [r.getMessage() for r in caplog.records]
    assert [ln.split(":")[0] for ln in lines] == [f"trial {k}/4 (trial {k - 1})" for k in (1, 2, 3, 4)]
    assert "out_of_bounds" in lines[1] and lines[-1].endswith("done")
    bar.on_run_end(run=None, results=[], interrupted=False)


def test_progress_off_logs_nothing(caplog):
    bar = ProgressBar(total_steps=10, n_trials=1, enabled=False)
    caplog.set_level(logging.INFO, logger="oslkit.progress")
    bar.on_run_start(run=None)
    bar.on_episode_start(trial_ids=[0], state=None)
    bar.on_episode_end(results=[_result(0)])
    assert not caplog.records


def test_a_run_into_a_log_file_reports_every_trial(run_cli):
    status, out, err = run_cli("+experiment=original_moth", "episode.trials=3", "output.plot=false",
                               "output.progress=true")
    assert status == 0, err
    text = out + err
    for k in (1, 2, 3):
        assert f"trial {k}/3 " in text
    assert "elapsed" in text and "left" in text


# ----------------------------------------------------------------------------- the estimate
def test_expected_max_is_exact():
    assert expected_max([3, 1, 2], 1) == pytest.approx(2.0)  # one draw: the mean
    # two draws from {1, 2, 3}: P(max = 1, 2, 3) = 1/9, 3/9, 5/9
    assert expected_max([1, 2, 3], 2) == pytest.approx((1 + 2 * 3 + 3 * 5) / 9)
    assert expected_max([7], 50) == pytest.approx(7.0)
    draws = np.random.default_rng(0).choice([10, 40, 90], size=(200_000, 4)).max(axis=1).mean()
    assert expected_max([10, 40, 90], 4) == pytest.approx(draws, rel=0.01)
    with pytest.raises(ValueError):
        expected_max([], 1)


def test_batch_steps_left_uses_the_best_information_there_is():
    # finished trials (of earlier batches) longer than k: the running robots' lengths given k;
    # the batch lasts as long as the longest of them
    assert batch_steps_left(20, 1, 1, [10, 30, 50], 100) == (pytest.approx(20.0),
                                                             "finished trials")
    assert batch_steps_left(20, 2, 0, [10, 30, 50], 100) == (pytest.approx(30 / 4 + 50 * 3 / 4
                                                                           - 20),
                                                             "finished trials")
    # none longer than k (the first batch): the 6 others end at the rate 4 did in 40 steps
    assert batch_steps_left(40, 6, 4, [10, 20, 30, 40], 400) == (pytest.approx(60.0),
                                                                 "this batch's rate")
    # never beyond the time limit
    assert batch_steps_left(40, 96, 4, [10, 20, 30, 40], 400) == (360.0, "this batch's rate")
    assert batch_steps_left(90, 1, 0, [100], 95) == (5.0, "finished trials")
    # nothing ended in this batch and nothing longer: only the time limit
    assert batch_steps_left(5, 3, 0, [2, 4], 100) == (95.0, "the time limit")
    assert batch_steps_left(5, 0, 3, [2, 4, 5], 100) == (0.0, "finished trials")


def _steps(bar: ProgressBar, clock: _Clock, n: int, seconds: float) -> None:
    for step in range(n):
        clock.now += seconds
        bar.on_step_end(step=step, observation=None, decision=None, command=None, state=None)


def _one_batch_of_ten(bar: ProgressBar, clock: _Clock) -> None:
    """One batch of 10 robots; one ends every 10 steps; steps take 1 s, from step 31 on 2 s."""
    bar.on_run_start(run=None)
    bar.on_episode_start(trial_ids=list(range(10)), state=None)
    for trial in range(4):
        _steps(bar, clock, 10, 2.0 if trial == 3 else 1.0)
        bar.on_episode_end(results=[_result(trial, Outcome.TIMEOUT if trial else Outcome.SUCCESS,
                                            steps=10 * (trial + 1))])


def test_one_batch_estimates_from_the_rate_trials_ended(caplog):
    """4 of 10 robots have ended by step 40, so the 6 others are expected to need 60 more
    steps, at the latest pace of 2 s: 2 min, where the bound allows 7 min 30 s."""
    clock = _Clock()
    bar = ProgressBar(total_steps=400, n_trials=10, clock=clock)
    caplog.set_level(logging.INFO, logger="oslkit.progress")
    _one_batch_of_ten(bar, clock)
    last = caplog.records[-1].getMessage()
    assert last.endswith("50 s elapsed, ~2 min 00 s left (estimate from 4 finished trials, the "
                         "others ending at the same rate), at most 7 min 30 s left"), last
    # after 10 steps 1 of 10 has ended: the 9 others within 90 steps
    first = caplog.records[0].getMessage()
    assert first.endswith("10 s elapsed, ~1 min 30 s left (estimate from 1 finished trial, the "
                          "others ending at the same rate), at most 6 min 30 s left"), first


def test_batches_estimate_from_earlier_trials_and_the_latest_pace(caplog):
    """6 trials in 3 batches of 2, ≤ 100 steps each. The first batch (1 s a step) ends at steps
    30 and 50; in the second, steps take 2 s, and a robot that has lasted 10 steps is expected
    to last as long as the earlier trials that lasted longer: (30 + 50) / 2 = 40 steps."""
    clock = _Clock()
    bar = ProgressBar(total_steps=3 * 100, n_trials=6, clock=clock)
    caplog.set_level(logging.INFO, logger="oslkit.progress")
    bar.on_run_start(run=None)
    bar.on_episode_start(trial_ids=[0, 1], state=None)
    _steps(bar, clock, 30, 1.0)
    bar.on_episode_end(results=[_result(0, steps=30)])
    _steps(bar, clock, 20, 1.0)
    bar.on_episode_end(results=[_result(1, steps=50)])
    clock.now += 4.0  # resetting for the next batch is not a step
    bar.on_episode_start(trial_ids=[2, 3], state=None)
    _steps(bar, clock, 10, 2.0)
    bar.on_episode_end(results=[_result(2, steps=10)])
    lines = [r.getMessage() for r in caplog.records]
    # 30 more steps of this batch, then the two to come as long: 30 s + 2 × 60 s
    assert lines[0].endswith("30 s elapsed, ~2 min 30 s left (estimate from 1 finished trial, "
                             "the others ending at the same rate), at most 4 min 30 s left")
    # the first batch took 50 s: the two to come, 100 s
    assert lines[1].endswith("50 s elapsed, ~1 min 40 s left (estimate from 2 finished trials),"
                             " at most 4 min 10 s left")
    # 30 steps at 2 s (the latest pace), then one batch of 50 s; the bound: 190 steps at the
    # mean pace (74 s / 60 steps)
    assert lines[2].endswith("1 min 14 s elapsed, ~1 min 50 s left (estimate from 3 finished "
                             "trials), at most 3 min 54 s left"), lines[2]


def test_the_estimate_is_never_above_the_bound(caplog):
    clock = _Clock()
    bar = ProgressBar(total_steps=60, n_trials=2, clock=clock)
    caplog.set_level(logging.INFO, logger="oslkit.progress")
    bar.on_run_start(run=None)
    bar.on_episode_start(trial_ids=[0, 1], state=None)
    _steps(bar, clock, 39, 0.01)
    _steps(bar, clock, 1, 10.0)  # one slow step: the latest pace is far above the mean
    bar.on_episode_end(results=[_result(0, steps=40)])
    # the other robot within the 20 steps left at the latest 1.009 s: 20.2 s; the bound,
    # 20 steps at the mean 0.26 s
    estimate = bar.estimate(clock.now - 100.0)
    assert estimate.expected_s == pytest.approx(estimate.at_most_s) == pytest.approx(5.195)
    assert caplog.records[-1].getMessage().endswith(
        "~5 s left (estimate from 1 finished trial, the others ending at the same rate), "
        "at most 5 s left")


class _Terminal(io.StringIO):
    """A stream that says it is a terminal, so tqdm shows its bar."""

    def isatty(self) -> bool:
        return True


def test_on_a_terminal_the_bar_shows_the_estimate(monkeypatch, caplog):
    screen = _Terminal()
    real = progress.tqdm

    def on_screen(*args, **kwargs):
        return real(*args, **{**kwargs, "file": screen, "delay": 0.0, "mininterval": 0.0})

    monkeypatch.setattr(progress, "tqdm", on_screen)
    clock = _Clock()
    bar = ProgressBar(total_steps=400, n_trials=10, clock=clock)
    caplog.set_level(logging.INFO, logger="oslkit.progress")
    _one_batch_of_ten(bar, clock)
    assert bar._bar is not None and not bar._bar.disable, "no bar on a terminal"
    assert bar._bar.n == 40
    assert bar._bar.desc.startswith("trials 4/10 (1 found), ~2 min 00 s left")
    bar._bar.refresh()
    assert "trials 4/10 (1 found), ~2 min 00 s left" in screen.getvalue()
    assert "40/400" in screen.getvalue()
    assert not caplog.records, "with a bar, no log line per trial"
    bar.on_run_end(run=None, results=[], interrupted=False)
    assert bar._bar is None
