"""Aggregate metrics of a set of trials: success rate with a Wilson interval, averaged travel
distance and search time (over all trials, as the paper averages them), path efficiency (over
the trials that found the source), and for policies that can fall back (an LLM whose reply
could not be read or whose backend failed) the share of fallback decisions.

Aborted trials (a stale sensor, the operator's abort key: :class:`oslkit.errors.TrialAborted`)
measured nothing about the policy: they are counted (``aborted``) and left out of every other
figure, so ``trials`` is the number of trials that ran to an end of their own."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .records import TrialResult
from .types import Outcome

__all__ = ["FALLBACK", "Summary", "markdown_table", "summarize", "summary_cells", "summary_markdown",
           "summary_rows", "wilson_interval"]

#: the per-trial counter (TrialResult.counters) of decisions a policy made by its fallback rule
FALLBACK = "fallback"


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95 % by default); (nan, nan) for n = 0."""
    if n <= 0:
        return float("nan"), float("nan")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # The bounds are exactly 0 (no successes) and 1 (all successes); rounding must not move them
    # inside, which would put the observed rate outside its own interval.
    low = 0.0 if successes <= 0 else max(0.0, centre - half)
    high = 1.0 if successes >= n else min(1.0, centre + half)
    return low, high


@dataclass(frozen=True)
class Summary:
    """The aggregate row of one experiment."""

    experiment: str
    trials: int
    successes: int
    success_rate: float
    success_ci_low: float
    success_ci_high: float
    distance_m_mean: float
    distance_m_sd: float
    time_s_mean: float
    time_s_sd: float
    #: over successful trials only (a failed search has no meaningful efficiency); NaN if none
    path_efficiency_mean: float
    timeouts: int
    out_of_bounds: int
    #: the policy's decisions over all trials
    decisions: int = 0
    #: how many of them were the policy's fallback; None for policies that never fall back
    fallback_decisions: int | None = None
    #: trials aborted (not counted in ``trials`` nor in any other figure)
    aborted: int = 0

    @property
    def fallback_share(self) -> float:
        """fallback_decisions / decisions (NaN for policies without a fallback)."""
        if self.fallback_decisions is None or self.decisions <= 0:
            return float("nan")
        return self.fallback_decisions / self.decisions

    def as_dict(self) -> dict:
        """The row of ``summary.csv``: every field, and the fallback share."""
        return {**asdict(self), "fallback_share": self.fallback_share}

    @classmethod
    def from_row(cls, row: Mapping[str, Any]) -> "Summary":
        """A Summary from a ``summary.csv`` row (strings; empty cells are missing values), also
        one written by an older version without the later fields."""
        values: dict[str, Any] = {}
        for f in fields(cls):
            text = row.get(f.name)
            if text is None:
                continue
            if text == "" or text == "nan":
                values[f.name] = None if f.name == "fallback_decisions" else float("nan")
            elif f.name == "experiment":
                values[f.name] = text
            else:
                number = float(text)
                values[f.name] = int(number) if str(f.type).startswith("int") else number
        return cls(**values)


def _mean_sd(values: np.ndarray) -> tuple[float, float]:
    if len(values) == 0:
        return float("nan"), float("nan")
    return float(values.mean()), float(values.std(ddof=1)) if len(values) > 1 else 0.0


def summarize(results: Sequence[TrialResult], experiment: str = "") -> Summary:
    """The Summary of ``results``; aborted trials are only counted."""
    aborted = sum(r.outcome == Outcome.ABORTED for r in results)
    if aborted:
        results = [r for r in results if r.outcome != Outcome.ABORTED]
    n = len(results)
    outcomes = [r.outcome for r in results]
    k = sum(o == Outcome.SUCCESS for o in outcomes)
    lo, hi = wilson_interval(k, n)
    dist = np.array([r.distance_m for r in results])
    time = np.array([r.time_s for r in results])
    eff = np.array([r.path_efficiency for r in results if r.success])
    d_mean, d_sd = _mean_sd(dist)
    t_mean, t_sd = _mean_sd(time)
    return Summary(experiment=experiment, trials=n, successes=k,
                   success_rate=k / n if n else float("nan"), success_ci_low=lo,
                   success_ci_high=hi, distance_m_mean=d_mean, distance_m_sd=d_sd,
                   time_s_mean=t_mean, time_s_sd=t_sd,
                   path_efficiency_mean=float(np.nanmean(eff)) if len(eff) else float("nan"),
                   timeouts=sum(o == Outcome.TIMEOUT for o in outcomes),
                   out_of_bounds=sum(o == Outcome.OUT_OF_BOUNDS for o in outcomes),
                   decisions=sum(r.decisions for r in results),
                   fallback_decisions=sum(r.counters[FALLBACK] for r in results)
                   if any(FALLBACK in r.counters for r in results) else None,
                   aborted=aborted)


def _cell(value: float, fmt: str) -> str:
    return "—" if math.isnan(value) else format(value, fmt)


def summary_cells(s: Summary, *, fallback: bool | None = None,
                  aborted: bool | None = None) -> dict[str, str]:
    """The human-readable cells of one summary row. ``fallback``: include the share of fallback
    decisions (default: when the policy reports fallbacks); ``aborted``: the count of aborted
    trials (default: when there are any)."""
    cells = {
        "experiment": s.experiment,
        "trials": str(s.trials),
        "success rate [95% CI]": f"{s.successes}/{s.trials} = {_cell(s.success_rate, '.2f')} "
                                 f"[{_cell(s.success_ci_low, '.2f')}, "
                                 f"{_cell(s.success_ci_high, '.2f')}]",
        "travel distance (m)": f"{_cell(s.distance_m_mean, '.2f')} ± {_cell(s.distance_m_sd, '.2f')}",
        "search time (s)": f"{_cell(s.time_s_mean, '.1f')} ± {_cell(s.time_s_sd, '.1f')}",
        "path efficiency": _cell(s.path_efficiency_mean, ".2f"),
        "timeout": str(s.timeouts),
        "out of bounds": str(s.out_of_bounds),
    }
    if aborted or (aborted is None and s.aborted):
        cells["aborted"] = str(s.aborted)
    if fallback or (fallback is None and s.fallback_decisions is not None):
        cells["fallback decisions"] = (
            "—" if s.fallback_decisions is None else
            f"{s.fallback_decisions}/{s.decisions} = {_cell(s.fallback_share, '.0%')}")
    return cells


def summary_rows(rows: Iterable[Summary]) -> list[dict[str, str]]:
    """The cells of several summaries with one set of columns: the fallback column is shown
    when any row's policy reports fallbacks, the aborted column when any row has aborted
    trials."""
    rows = list(rows)
    fallback = any(s.fallback_decisions is not None for s in rows)
    aborted = any(s.aborted for s in rows)
    return [summary_cells(s, fallback=fallback, aborted=aborted) for s in rows]


def markdown_table(rows: Sequence[dict[str, str]]) -> str:
    """A Markdown table from rows of equal keys."""
    if not rows:
        return ""
    header = list(rows[0])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(r.get(h, "")) for h in header) + " |" for r in rows]
    return "\n".join(lines)


def summary_markdown(rows: Iterable[Summary]) -> str:
    """SR [95 % CI], averaged TD (m) and ST (s) ± sd, path efficiency, outcome counts, and the
    share of fallback decisions for policies that report them."""
    return markdown_table(summary_rows(rows))
