"""On a paced platform (a real clock) every step records its overrun and decision latency."""

from __future__ import annotations

import csv

import numpy as np

from oslkit.recording import TrialRecorder

RUN = ["episode.start.mode=fixed", "episode.start.positions=[[150,10]]", "episode.trials=1",
       "episode.time_limit_s=12", "episode.decision_period_steps=3"]


def test_overruns_are_counted_per_trial_and_latency_recorded_per_decision(make_session, tmp_path):
    session = make_session(*RUN, run_dir=tmp_path)
    platform = session.pipeline.platform
    platform.paced = True  # a stand-in for a robot's clock: every 4th step starts late
    platform.wait_for_step = lambda step: step % 4 == 1
    session.pm.register(TrialRecorder(tmp_path))
    (result,) = session.run_trials()
    late_steps = [k for k in range(result.steps) if k % 4 == 1]
    assert result.counters["overrun"] == len(late_steps)
    latency = result.columns["info.decision_latency_s"][: result.steps]
    decided = np.arange(result.steps) % 3 == 0
    assert np.isfinite(latency[decided]).all() and (latency[decided] >= 0).all()
    assert np.isnan(latency[~decided]).all()  # held steps asked nobody
    row = next(csv.DictReader(open(tmp_path / "trials.csv")))
    assert int(row["overrun"]) == len(late_steps)
    header = open(tmp_path / "steps.csv").readline().strip().split(",")
    assert {"info.decision_latency_s", "info.overrun"} <= set(header)


def test_the_simulation_records_neither(make_session):
    (result,) = make_session(*RUN).run_trials()
    assert "overrun" not in result.counters
    assert not any(k.startswith("info.decision_latency") for k in result.columns)
