"""Ending trials early: TrialAborted (a stale sensor, the operator's key) and the geofence."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from oslkit import hookimpl
from oslkit.errors import ConfigError, TrialAborted
from oslkit.loop import ContractError
from oslkit.metrics import summarize, summary_markdown
from oslkit.plugins import make_plugin_manager
from oslkit.recording import TrialRecorder
from oslkit.types import Outcome

STARTS = ["episode.start.mode=fixed", "episode.start.positions=[[150,10],[120,-20],[170,40]]",
          "episode.trials=3", "episode.time_limit_s=60"]


class AbortAt:
    """Raises TrialAborted at step ``step`` of the first batch, naming ``robots`` (None: all)."""

    def __init__(self, step, robots=None, outcome=None):
        self.step, self.robots, self.outcome, self.fired = step, robots, outcome, 0

    @hookimpl
    def on_step_start(self, step, state, agent_ids):
        if step == self.step and not self.fired:
            self.fired += 1
            raise TrialAborted("odometry stale for 0.6 s", self.robots, self.outcome)


class CountStops:
    def __init__(self, session):
        actuator = session.pipeline.actuator
        self.stops, original = 0, actuator.stop

        def stop():
            self.stops += 1
            original()

        actuator.stop = stop


def _session(make_session, plugin, *extra, run_dir=None):
    pm = make_plugin_manager()
    pm.register(plugin)
    return make_session(*STARTS, *extra, run_dir=run_dir, pm=pm)


def test_an_aborted_robot_ends_there_and_the_others_go_on(make_session, tmp_path):
    whole = make_session(*STARTS).run_trials()
    session = _session(make_session, AbortAt(5, robots=[1]), run_dir=tmp_path)
    session.pm.register(TrialRecorder(tmp_path))
    results = session.run_trials()
    aborted = results[1]
    assert aborted.outcome == Outcome.ABORTED and aborted.reason == "odometry stale for 0.6 s"
    assert aborted.steps == 5 and len(aborted.trajectory) == 6
    # its record is the undisturbed run's up to the abort, then where it stood
    assert np.array_equal(aborted.trajectory, whole[1].trajectory[:6])
    # the others repeated step 5 and ended as without the abort
    for r, w in zip([results[0], results[2]], [whole[0], whole[2]]):
        assert (r.outcome, r.steps) == (w.outcome, w.steps) and r.reason == ""
        assert np.array_equal(r.trajectory, w.trajectory)
    rows = list(csv.DictReader(open(tmp_path / "trials.csv")))
    assert [row["outcome"] for row in rows].count("aborted") == 1
    assert {row["reason"] for row in rows} == {"", "odometry stale for 0.6 s"}


def test_aborting_every_robot_stops_the_actuator_and_the_next_batch_runs(make_session):
    session = _session(make_session, AbortAt(3), "episode.batch_size=2")
    stops = CountStops(session)
    results = session.run_trials()
    assert [r.outcome for r in results[:2]] == [Outcome.ABORTED] * 2
    assert results[2].outcome != Outcome.ABORTED and results[2].steps > 3
    assert stops.stops >= 2  # once at the abort, once at the end of the run


def test_the_summary_leaves_aborted_trials_out_and_counts_them(make_session):
    results = _session(make_session, AbortAt(2, robots=[0])).run_trials()
    summary = summarize(results, "x")
    assert summary.aborted == 1 and summary.trials == 2
    assert summary.successes == sum(r.success for r in results[1:])
    assert summary_markdown([summary]).splitlines()[0].endswith("| aborted |")
    assert "aborted" not in summary_markdown([summarize(results[1:], "y")]).splitlines()[0]


def test_naming_a_robot_that_is_not_active_is_a_contract_error(make_session):
    with pytest.raises(ContractError, match=r"not active in this batch"):
        _session(make_session, AbortAt(2, robots=[7])).run_trials()


def test_an_abort_can_say_out_of_bounds(make_session):
    results = _session(make_session, AbortAt(1, robots=[2], outcome="out_of_bounds")).run_trials()
    assert results[2].outcome == Outcome.OUT_OF_BOUNDS and results[2].steps == 1


# ------------------------------------------------------------------ the geofence
EDGE = ["episode.start.mode=fixed", "episode.start.positions=[[150,85],[120,0]]",
        "episode.trials=2", "episode.time_limit_s=300", "episode.start.heading_deg=90"]


def test_the_geofence_stops_a_robot_before_the_margin(make_session):
    free = make_session(*EDGE).run_trials()
    fenced = make_session(*EDGE, "episode.geofence_margin_m=0.05").run_trials()
    area = make_session(*EDGE).pipeline.world.area
    margin = 0.05 / area.unit_m
    hit = [r for r in fenced if r.outcome == Outcome.OUT_OF_BOUNDS]
    assert hit, "no fenced robot ended out_of_bounds"
    for r in fenced:
        x, y = r.trajectory[:, 0], r.trajectory[:, 1]
        # never inside the margin: the step that would have gone there was not executed
        assert (x >= area.x_min + margin).all() and (x <= area.x_max - margin).all()
        assert (y >= area.y_min + margin).all() and (y <= area.y_max - margin).all()
    for r in hit:
        assert r.reason.startswith("geofence: ") and "0.05 m of the arena's edge" in r.reason
    # without the fence those robots went further (the fence changed something)
    assert any(f.steps < u.steps or f.outcome != u.outcome
               for f, u in zip(fenced, free) if f.outcome == Outcome.OUT_OF_BOUNDS)


def test_a_geofence_with_no_room_or_starts_outside_it_is_a_config_error(make_session):
    with pytest.raises(ConfigError, match=r"geofence_margin_m=2 leaves no room"):
        make_session(*EDGE, "episode.geofence_margin_m=2").pipeline
    with pytest.raises(ConfigError, match=r"outside the geofence, 0.3 m inside"):
        make_session(*EDGE, "episode.geofence_margin_m=0.3").pipeline
