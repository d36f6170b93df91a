"""Aggregate metrics against known values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from oslkit.metrics import summarize, summary_markdown, wilson_interval
from oslkit.records import TrialResult
from oslkit.types import Outcome


@pytest.mark.parametrize("k,n,low,high", [
    (57, 100, 0.4720, 0.6628),
    (0, 10, 0.0, 0.2775),
    (10, 10, 0.7225, 1.0),
    (5, 10, 0.2366, 0.7634),
    (1, 2, 0.0945, 0.9055),
    (30, 100, 0.2189, 0.3958),
])
def test_wilson_interval_known_values(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=6e-4) and hi == pytest.approx(high, abs=6e-4)
    assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_wilson_interval_is_symmetric_and_narrows():
    lo, hi = wilson_interval(3, 20)
    mlo, mhi = wilson_interval(17, 20)
    assert (lo, hi) == pytest.approx((1 - mhi, 1 - mlo))
    assert np.diff(wilson_interval(500, 1000)) < np.diff(wilson_interval(50, 100))
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def trial(i: int, outcome: Outcome, distance_m: float, time_s: float, straight_m: float):
    path = np.array([[100.0, 0.0], [90.0, 0.0]])
    return TrialResult(trial=i, outcome=outcome, steps=int(time_s), time_s=time_s,
                       distance_m=distance_m, straight_line_m=straight_m, start=path[0],
                       final=path[-1], trajectory=path)


def test_summarize_hand_built_trials():
    results = [trial(0, Outcome.SUCCESS, 1.0, 10.0, 0.5),
               trial(1, Outcome.SUCCESS, 2.0, 20.0, 2.0),
               trial(2, Outcome.TIMEOUT, 3.0, 400.0, 1.0),
               trial(3, Outcome.OUT_OF_BOUNDS, 6.0, 50.0, 1.5)]
    s = summarize(results, "hand")
    assert (s.experiment, s.trials, s.successes) == ("hand", 4, 2)
    assert s.success_rate == 0.5
    assert (s.success_ci_low, s.success_ci_high) == pytest.approx(wilson_interval(2, 4))
    assert s.distance_m_mean == pytest.approx(3.0)
    assert s.distance_m_sd == pytest.approx(math.sqrt(14 / 3))  # sample sd of 1, 2, 3, 6
    assert s.time_s_mean == pytest.approx(120.0)
    assert s.time_s_sd == pytest.approx(np.std([10, 20, 400, 50], ddof=1))
    assert s.path_efficiency_mean == pytest.approx(0.75)  # successes only: 0.5 and 1.0
    assert (s.timeouts, s.out_of_bounds) == (1, 1)
    table = summary_markdown([s])
    assert "2/4 = 0.50 [" in table and "3.00 ± 2.16" in table and "| hand |" in table


def test_summarize_single_and_empty():
    one = summarize([trial(0, Outcome.TIMEOUT, 2.5, 400.0, 1.0)])
    assert one.successes == 0 and one.distance_m_sd == 0.0 and math.isnan(one.path_efficiency_mean)
    assert one.success_ci_low == 0.0 and one.success_ci_high == pytest.approx(0.7935, abs=1e-3)
    empty = summarize([])
    assert empty.trials == 0 and math.isnan(empty.success_rate)


def test_path_efficiency_only_for_trials_that_found_the_source():
    found = trial(0, Outcome.SUCCESS, 2.0, 20.0, 1.5)
    assert found.path_efficiency == pytest.approx(0.75)
    # a robot that left the map after 0.32 m from 1.5 m away would "score" 4.7
    for outcome in (Outcome.OUT_OF_BOUNDS, Outcome.TIMEOUT):
        assert trial(1, outcome, 0.32, 5.0, 1.5).path_efficiency is None


def test_summary_without_a_success_shows_no_efficiency_and_round_trips_through_csv(tmp_path):
    import csv

    from oslkit.metrics import Summary
    from oslkit.recording import write_summary

    s = summarize([trial(0, Outcome.OUT_OF_BOUNDS, 0.32, 5.0, 1.5)], "lost")
    assert math.isnan(s.path_efficiency_mean)
    assert "| — |" in summary_markdown([s])  # not "nan"
    csv_path, _ = write_summary(s, tmp_path)
    row = next(csv.DictReader(open(csv_path, encoding="utf-8")))
    assert row["path_efficiency_mean"] == "" and row["fallback_decisions"] == ""
    back = Summary.from_row(row)
    assert back.trials == 1 and back.fallback_decisions is None and math.isnan(back.path_efficiency_mean)


def _llm_trial(i: int, decisions: int, fallbacks: int):
    r = trial(i, Outcome.TIMEOUT, 1.0, 10.0, 1.0)
    r.decisions, r.counters = decisions, {"fallback": fallbacks}
    return r


def test_share_of_fallback_decisions_in_the_summary_and_its_table():
    s = summarize([_llm_trial(0, 6, 6), _llm_trial(1, 4, 3)], "flipped_3shot")
    assert (s.decisions, s.fallback_decisions) == (10, 9)
    assert s.fallback_share == pytest.approx(0.9)
    assert s.as_dict()["fallback_share"] == pytest.approx(0.9)
    table = summary_markdown([s])
    assert "fallback decisions" in table and "9/10 = 90%" in table
    # a policy without a fallback (moth) has no such column, unless a row beside it has one
    moth = summarize([trial(0, Outcome.SUCCESS, 1.0, 10.0, 1.0)], "moth")
    assert moth.fallback_decisions is None and math.isnan(moth.fallback_share)
    assert "fallback" not in summary_markdown([moth])
    both = summary_markdown([moth, s])
    assert "| moth |" in both and both.splitlines()[2].rstrip().endswith("| — |")
