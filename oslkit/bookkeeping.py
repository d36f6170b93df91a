"""The loop's bookkeeping: each robot's rows, distance and counts, and its TrialResult.

Kept out of :func:`oslkit.loop.run_batch` so that the loop reads top to bottom. One table
(B, rows, columns) holds the trajectory (columns x, y) and, with ``record_steps``, the other
step columns: row k of a robot holds where it was at step k and what it sensed and did there;
the row after its last step holds only its final position (NaN elsewhere). Rows past a robot's
end are never read, so the table needs no NaN fill (np.empty). Robot-major, so that the rows of
a finished robot are one contiguous block to copy out.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .records import TrialResult
from .stepper import StepResult
from .types import Command, Observation, Outcome

__all__ = ["EpisodeBook", "STEP_COLUMNS"]

#: Per-step columns recorded for every trial (besides any numeric ``Decision.info`` arrays).
STEP_COLUMNS = ("x", "y", "heading_rad", "concentration", "concentration_norm", "wind_u",
                "wind_v", "action", "command_heading_rad", "speed_mps")

#: outcome codes of the bookkeeping (integer arrays are cheaper than object ones)
_OUTCOMES = (Outcome.SUCCESS, Outcome.OUT_OF_BOUNDS, Outcome.TIMEOUT, Outcome.ABORTED)
_SUCCESS, _OUT_OF_BOUNDS, _TIMEOUT = 0, 1, 2


class EpisodeBook:
    """Records a batch's steps and turns the robots that end into TrialResults."""

    def __init__(self, spec: Any, area: Any, trial_ids: np.ndarray) -> None:
        self.spec, self.area = spec, area
        self.trial_ids = np.asarray(trial_ids)
        self.batch = batch = len(self.trial_ids)
        self.names = STEP_COLUMNS if spec.record_steps else STEP_COLUMNS[:2]
        self.table = np.empty((batch, spec.max_steps + 1, len(self.names)))
        self.info_columns: dict[str, np.ndarray] = {}
        self.counters: dict[str, np.ndarray] = {}
        self.distance_units = np.zeros(batch)

    def record(self, step: int, ids: np.ndarray, out: StepResult) -> None:
        """Add step ``step`` of the active robots ``ids``: distance, the step row, the info."""
        sel: slice | np.ndarray = slice(None) if len(ids) == self.batch else ids
        moved = out.new_position - out.old_position
        self.distance_units[sel] += np.hypot(moved[:, 0], moved[:, 1])
        _record(self.table[:, step], sel, out.obs, out.actions, out.command, self.spec.record_steps)
        for key, value in out.decision.info.items():  # moth: no info, no cost
            _record_info(self.info_columns, self.counters, key, value, step, ids,
                         self.table.shape[1], self.batch, self.spec.record_steps)

    def finish(self, step: int, ids: np.ndarray, out: StepResult,
               last: bool) -> tuple[list[TrialResult], np.ndarray]:
        """(results of the robots that ended at step ``step``, the robots still active).

        Success first, then leaving the map; an episode still inside at the limit timed out.
        """
        ended = np.ones(len(ids), bool) if last else out.success | ~out.inside
        ended_ids, active = ids[ended], ids[~ended]
        outcomes = np.where(out.success[ended], _SUCCESS,
                            np.where(out.inside[ended], _TIMEOUT, _OUT_OF_BOUNDS))
        last_row = np.full((len(ended_ids), len(self.names)), np.nan)  # the final position only
        last_row[:, :2] = out.new_position[ended]
        self.table[ended_ids, step + 1] = last_row
        return _trial_results(ended_ids, step + 1, self.table, self.names, self.info_columns,
                              self.trial_ids, outcomes, self.distance_units, self.counters,
                              self.spec, self.area), active

    def abort(self, step: int, ids: np.ndarray, aborted: np.ndarray, position: np.ndarray,
              outcome: Outcome, reason: str) -> tuple[list[TrialResult], np.ndarray]:
        """(results of the robots ``aborted`` — a subset of the active ``ids`` — ended during
        step ``step`` with ``outcome`` and ``reason``, the robots still active).

        Step ``step`` did not complete for them: their record holds steps 0…step-1 and, in row
        ``step``, their last known ``position`` (B, 2)."""
        ended = np.isin(ids, aborted)
        ended_ids, active = ids[ended], ids[~ended]
        last_row = np.full((len(ended_ids), len(self.names)), np.nan)
        last_row[:, :2] = position[ended_ids]
        self.table[ended_ids, step] = last_row
        codes = np.full(len(ended_ids), _OUTCOMES.index(outcome))
        return _trial_results(ended_ids, step, self.table, self.names, self.info_columns,
                              self.trial_ids, codes, self.distance_units, self.counters,
                              self.spec, self.area, reason=reason), active


def _record(row: np.ndarray, sel: slice | np.ndarray, obs: Observation, actions: np.ndarray,
            command: Command, record_steps: bool) -> None:
    """Write one step's row (B, columns) at robots ``sel``: the position and, with
    ``record_steps``, the other STEP_COLUMNS."""
    if not record_steps:
        row[sel, :2] = obs.position
        return
    values = (obs.position[:, 0], obs.position[:, 1], obs.heading_rad, obs.concentration,
              obs.concentration_norm, obs.wind_u, obs.wind_v, actions, command.heading_rad,
              command.speed_mps)
    try:
        stacked = np.array(values, dtype=np.float64)  # (10, n): one write instead of ten
    except ValueError:  # a value of another shape (e.g. a scalar speed from an override)
        stacked = None
    if stacked is not None and stacked.shape == (len(values), len(obs.agent_ids)):
        row[sel] = stacked.T
        return
    for j, value in enumerate(values):
        row[sel, j] = value


def _record_info(columns: dict[str, np.ndarray], counters: dict[str, np.ndarray], key: str,
                 value: Any, step: int, ids: np.ndarray, rows: int, batch: int,
                 record_steps: bool) -> None:
    """Boolean per-robot info arrays are counted per trial (``fallback``: the summary's share of
    fallback decisions, with or without step records); with ``record_steps``, numeric ones
    also become step columns."""
    if not isinstance(value, np.ndarray) or value.shape != (len(ids),) or value.dtype.kind not in "biuf":
        return  # lists (texts, prompts, replies) are for decision recorders, not step columns
    if value.dtype.kind == "b":
        counters.setdefault(key, np.zeros(batch, dtype=np.int64))[ids] += value
    if record_steps:
        col = columns.setdefault(f"info.{key}", np.full((rows, batch), np.nan))
        col[step, ids] = value


def _trial_results(ended_ids: np.ndarray, n: int, table: np.ndarray, names: tuple[str, ...],
                   info_columns: Mapping[str, np.ndarray], trial_ids: np.ndarray,
                   outcomes: np.ndarray, distance_units: np.ndarray,
                   counters: Mapping[str, np.ndarray], spec: Any,
                   area: Any, reason: str = "") -> list[TrialResult]:
    """The results of the robots ``ended_ids``, which all ended after ``n`` steps, with
    ``outcomes`` (codes into _OUTCOMES) and ``reason`` (aborted trials).

    Their rows are copied out of the table in one go; each result's arrays are views of the
    copies: ``paths`` (robots, n + 1, 2) and ``block`` (robots, columns, n + 1), in which every
    column of a trial is contiguous.
    """
    rows = table[ended_ids, : n + 1]  # (robots, n + 1, columns)
    paths = np.ascontiguousarray(rows[:, :, :2])  # no copy without step columns
    block = np.ascontiguousarray(rows.transpose(0, 2, 1)) if len(names) > 2 else None
    starts, finals = paths[:, 0].copy(), paths[:, -1].copy()
    # the per-robot scalars as Python lists, one numpy call per field rather than per robot
    straight = np.hypot(starts[:, 0] - area.source_x, starts[:, 1] - area.source_y)
    straight_m = (straight * area.unit_m).tolist()
    distance_m = (distance_units[ended_ids] * area.unit_m).tolist()
    trials = trial_ids[ended_ids].tolist()
    members = [_OUTCOMES[code] for code in outcomes.tolist()]
    counts = {k: v[ended_ids].tolist() for k, v in counters.items()}
    time_s = n * spec.dt_s
    # every robot of a batch decides at steps 0, P, 2P, … (P the decision period) while active
    decisions = -(-n // spec.decision_period_steps)
    results = []
    for e, b in enumerate(ended_ids.tolist()):
        columns = dict(zip(names, block[e])) if block is not None else {}
        for key, col in info_columns.items():
            columns[key] = col[: n + 1, b].copy()
        results.append(TrialResult(
            trial=trials[e], outcome=members[e], steps=n, time_s=time_s,
            distance_m=distance_m[e], straight_line_m=straight_m[e], start=starts[e],
            final=finals[e], trajectory=paths[e], columns=columns,
            counters={k: c[e] for k, c in counts.items()}, decisions=decisions, reason=reason))
    return results
