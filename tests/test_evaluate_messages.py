"""What an evaluation run says when it starts and when it stops early (issue 20, part 4): a run
that ended no trial says nothing about kept trials, aborted trials are not counted as finished,
and a run without a simulated plume does not say "on none"."""

from __future__ import annotations

import logging

import pytest

from oslkit import hookimpl
from oslkit.errors import ServiceError, TrialAborted
from oslkit.plugins import make_plugin_manager
from oslkit_plugins.evaluate import EvaluateConfig, EvaluateTask, kept_line

STARTS = ["episode.start.mode=fixed", "episode.start.positions=[[150,10],[120,-20],[170,40]]",
          "episode.trials=3", "episode.batch_size=1", "episode.time_limit_s=20",
          "output.plot=false"]


class FailInTrial:
    """In the batch of trial ``trial`` (batch size 1): abort it at step 1 (``abort=True``) or
    fail as a lost service would."""

    def __init__(self, fail_in_batch: int, abort_batches: tuple[int, ...] = ()) -> None:
        self.fail_in_batch, self.abort_batches, self.batch = fail_in_batch, abort_batches, -1

    @hookimpl
    def on_episode_start(self, trial_ids, state):
        self.batch += 1

    @hookimpl
    def on_step_start(self, step, state, agent_ids):
        if self.batch == self.fail_in_batch:
            raise ServiceError("the LLM server stopped answering")
        if self.batch in self.abort_batches and step == 1:
            raise TrialAborted("odometry stale for 0.6 s")


def _run(make_session, tmp_path, plugin, caplog) -> list[str]:
    pm = make_plugin_manager()
    pm.register(plugin)
    session = make_session(*STARTS, run_dir=tmp_path, pm=pm)
    with caplog.at_level(logging.INFO, logger="oslkit"):
        with pytest.raises(ServiceError):
            EvaluateTask(EvaluateConfig()).run(session)
    return [r.getMessage() for r in caplog.records if r.name == "oslkit.evaluate"]


def test_a_run_stopped_before_any_trial_ended_says_nothing_about_kept_trials(
        make_session, tmp_path, caplog):
    lines = _run(make_session, tmp_path, FailInTrial(0), caplog)
    assert not [line for line in lines if "kept" in line or "had finished" in line], lines
    assert not (tmp_path / "summary.csv").exists()


def test_aborted_trials_are_not_counted_as_finished(make_session, tmp_path, caplog):
    # trial 0 finishes (a timeout at worst), trial 1 is aborted, trial 2's service fails
    lines = _run(make_session, tmp_path, FailInTrial(2, abort_batches=(1,)), caplog)
    kept = [line for line in lines if "kept" in line]
    assert len(kept) == 1, lines
    assert "stopped: 1 of 3 trials had finished and are kept" in kept[0]
    assert "1 more was aborted" in kept[0]


def test_kept_line():
    from oslkit.records import TrialResult  # noqa: F401  (the outcome is all it reads)
    from oslkit.types import Outcome

    class R:
        def __init__(self, outcome):
            self.outcome = outcome

    assert kept_line("stopped", [], 10, None, True) is None
    assert kept_line("interrupted", [], 10, None, True) == (
        "interrupted before any trial ended: no trial was kept")
    assert kept_line("interrupted", [], 10, "/runs/x", True) == (
        "interrupted before any trial ended: no trial was kept (/runs/x holds the run's config "
        "and log)")
    line = kept_line("interrupted", [R(Outcome.SUCCESS), R(Outcome.ABORTED), R(Outcome.ABORTED)],
                     10, "/runs/x", False)
    assert line == ("interrupted: 1 of 10 trials had finished and are kept in /runs/x "
                    "(trials.csv); 2 more were aborted (kept in trials.csv with the reason)")


def test_the_start_line_names_the_plume_or_says_there_is_none(make_session):
    from types import SimpleNamespace

    from oslkit_plugins.evaluate import _where

    session = make_session("+experiment=original_moth", "episode.trials=1")
    assert _where(session.pipeline) == "on windtunnel"
    # a robot run (+setup=turtlebot3) has plume_source=none and a ROS platform
    robot = SimpleNamespace(plume_source=SimpleNamespace(name="none"),
                            platform=SimpleNamespace(name="ros"))
    assert _where(robot) == "on platform ros, no simulated plume"


class CtrlCAtStart:
    @hookimpl
    def on_step_start(self, step, state, agent_ids):
        raise KeyboardInterrupt


def test_an_interrupt_before_any_trial_ended_leaves_no_empty_trials_file(
        make_session, tmp_path, caplog):
    (tmp_path / "trials.csv").write_text("a previous run's trials\n")  # a reused folder
    pm = make_plugin_manager()
    pm.register(CtrlCAtStart())
    session = make_session(*STARTS, run_dir=tmp_path, pm=pm)
    with caplog.at_level(logging.INFO, logger="oslkit"):
        assert EvaluateTask(EvaluateConfig()).run(session) == 130
    assert not (tmp_path / "trials.csv").exists() and not (tmp_path / "steps.csv").exists()
    said = [r.getMessage() for r in caplog.records if "no trial was kept" in r.getMessage()]
    assert said and str(tmp_path) in said[0], said
