"""Progress where no bar can be shown: one log line per finished trial, with an estimate."""

from __future__ import annotations

import logging

import numpy as np

from oslkit.progress import ProgressBar, format_duration
from oslkit.records import TrialResult
from oslkit.types import Outcome


def _result(trial: int, outcome: Outcome = Outcome.SUCCESS) -> TrialResult:
    path = np.zeros((2, 2))
    return TrialResult(trial=trial, outcome=outcome, steps=3, time_s=3.0, distance_m=1.0,
                       straight_line_m=1.0, start=path[0], final=path[1], trajectory=path)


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
