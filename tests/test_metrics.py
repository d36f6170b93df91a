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
