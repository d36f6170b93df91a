"""The episode loop: sense → encode → retrieve → decide → act, for a batch in lockstep.

Every stage is a plain method call on the one configured component, with arrays that have a
leading batch axis. Robots whose episode ended drop out of the active set (so an LLM is never
asked about a finished robot); the rest go on. There is no per-robot Python loop on the hot
path: per-robot work happens only once, when an episode ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .config import MotionConfig
from .errors import OslkitError
from .interfaces import Actuator, Encoder, LLMBackend, Policy, PlumeSource, Retriever, Sensor
from .motion import command_for
from .records import TrialResult
from .types import Command, Decision, Observation, Outcome, RobotState

__all__ = ["ContractError", "EpisodeSpec", "Pipeline", "REQUIRED_CHANNELS", "run_batch"]

#: Channels the configured sensors must provide between them.
REQUIRED_CHANNELS = ("concentration", "concentration_norm", "wind_u", "wind_v")

#: Per-step columns recorded for every trial (besides any numeric ``Decision.info`` arrays).
STEP_COLUMNS = ("x", "y", "heading_rad", "concentration", "concentration_norm", "wind_u",
                "wind_v", "action", "command_heading_rad", "speed_mps")


class ContractError(OslkitError):
    """A component returned something its interface does not allow (a plugin bug)."""


@dataclass
class Pipeline:
    """The configured components of a run, one per stage."""

    plume_source: PlumeSource
    sensors: Mapping[str, Sensor]
    encoder: Encoder
    retriever: Retriever
    policy: Policy
    actuator: Actuator
    llm_backend: LLMBackend | None = None

    def components(self) -> dict[str, Any]:
        out: dict[str, Any] = {"plume_source": self.plume_source}
        out.update({f"sensors.{k}": s for k, s in self.sensors.items()})
        out.update(encoder=self.encoder, retriever=self.retriever, llm_backend=self.llm_backend,
                   policy=self.policy, actuator=self.actuator)
        return out


@dataclass(frozen=True)
class EpisodeSpec:
    """How episodes run and end, in loop terms."""

    dt_s: float
    max_steps: int
    success_radius_units: float
    motion: MotionConfig
    record_steps: bool = True
    #: the policy is asked every this many steps; in between, robots repeat their last action
    decision_period_steps: int = 1

    @classmethod
    def from_config(cls, *, dt_s: float, time_limit_s: float, success_radius_m: float,
                    unit_m: float, motion: MotionConfig, record_steps: bool = True,
                    decision_period_steps: int = 1) -> "EpisodeSpec":
        return cls(dt_s=dt_s, max_steps=max(1, math.ceil(time_limit_s / dt_s - 1e-9)),
                   success_radius_units=success_radius_m / unit_m, motion=motion,
                   record_steps=record_steps, decision_period_steps=decision_period_steps)


class _NoHook:
    """A hook caller without implementations."""

    def __call__(self, **kwargs: Any) -> None:
        return None

    def get_hookimpls(self) -> list:
        return []


class _NoHooks:
    """Stands in for ``pm.hook`` when a batch runs without a plugin manager."""

    def __getattr__(self, name: str) -> Any:
        return _NoHook()


def _call(caller: Any, **kwargs: Any) -> Any:
    """``caller(**kwargs)``, skipped (returning None, as pluggy would) while no plugin implements
    the hook: a pluggy call costs microseconds even then, and the loop makes three per step."""
    impls = getattr(caller, "get_hookimpls", None)
    if impls is not None and not impls():
        return None
    return caller(**kwargs)


def _check_decision(decision: Decision, n: int, policy: Policy) -> np.ndarray:
    actions = np.asarray(decision.actions)
    if actions.shape != (n,) or actions.dtype.kind not in "iu":
        raise ContractError(f"policy {policy.name!r} returned actions of shape {actions.shape} "
                            f"and dtype {actions.dtype}; expected ({n},) integers")
    n_actions = decision.action_set.n
    if n and (np.minimum.reduce(actions) < 0 or np.maximum.reduce(actions) >= n_actions):
        raise ContractError(f"policy {policy.name!r} returned action ids outside 0…{n_actions - 1} "
                            f"({', '.join(decision.action_set.labels)}): {np.unique(actions)}")
    return actions


def run_batch(pipeline: Pipeline, spec: EpisodeSpec, start: np.ndarray, heading_rad: np.ndarray,
              trial_ids: np.ndarray, hook: Any = None) -> list[TrialResult]:
    """Run one batch of episodes to the end; return their results ordered by trial id.

    Args:
        start: (B, 2) start positions in map units. heading_rad: (B,) start headings.
        trial_ids: (B,) trial numbers reported in the results.
        hook: ``pm.hook`` of a plugin manager (observer and veto hooks), or None.

    ``on_episode_end`` is called at the step each episode ends, so a recorder can write it
    before the rest of the batch finishes; a KeyboardInterrupt leaves those trials written.
    """
    hook = hook if hook is not None else _NoHooks()
    plume, policy, actuator = pipeline.plume_source, pipeline.policy, pipeline.actuator
    area = plume.area
    batch = len(start)
    trial_ids = np.asarray(trial_ids)

    for sensor in pipeline.sensors.values():
        sensor.reset(batch)
    policy.reset(batch)
    state = actuator.reset(np.asarray(start, dtype=np.float64), np.asarray(heading_rad, dtype=np.float64))
    hook.on_episode_start(trial_ids=trial_ids, state=state)

    # One table (B, rows, columns) holds the trajectory (columns x, y) and, with record_steps,
    # the other step columns. Row k of a robot holds where it was at step k and what it sensed
    # and did there; the row after its last step holds only its final position (NaN elsewhere).
    # Rows past a robot's end are never read, so the table needs no NaN fill (np.empty). Robot-
    # major, so that the rows of a finished robot are one contiguous block to copy out.
    names = STEP_COLUMNS if spec.record_steps else STEP_COLUMNS[:2]
    table = np.empty((batch, spec.max_steps + 1, len(names)))
    info_columns: dict[str, np.ndarray] = {}
    counters: dict[str, np.ndarray] = {}
    distance_units = np.zeros(batch)
    ids = np.arange(batch)  # the active robots, ascending
    held = np.zeros(batch, dtype=np.int64)  # each robot's last action (decision periods > 1)
    held_set = policy.action_set
    results: list[TrialResult] = []

    for step in range(spec.max_steps):
        full = len(ids) == batch
        # While every robot is active, index with a slice: cheaper than the fancy index `ids`.
        sel: slice | np.ndarray = slice(None) if full else ids
        _call(hook.on_step_start, step=step, state=state, agent_ids=ids)
        # take(axis=0): several times faster than fancy indexing for the rows of (B, 2)
        pose = state if full else RobotState(state.position.take(ids, axis=0),
                                             state.heading_rad[ids])

        # sense
        channels: dict[str, np.ndarray] = {}
        for sensor in pipeline.sensors.values():
            channels.update(sensor.read(pose, step, ids))
        obs = Observation(step=step, time_s=step * spec.dt_s, agent_ids=ids,
                          position=pose.position, heading_rad=pose.heading_rad,
                          concentration=channels["concentration"],
                          concentration_norm=channels["concentration_norm"],
                          wind_u=channels["wind_u"], wind_v=channels["wind_v"], channels=channels)
        # encode → retrieve → decide, every decision_period_steps; in between each robot
        # repeats its last action (its heading follows the current wind through Eq. 4)
        if step % spec.decision_period_steps == 0:
            encoded = pipeline.encoder.encode(obs)
            retrieved = pipeline.retriever.retrieve(encoded)
            decision = policy.decide(obs, encoded, retrieved)
            actions = _check_decision(decision, len(ids), policy)
            if spec.decision_period_steps > 1:
                held[sel] = actions
                held_set = decision.action_set
        else:
            actions = held[sel] if full else held.take(ids)
            decision = Decision(actions, held_set)
        # act
        command = command_for(decision, obs, spec.motion)
        override = _call(hook.override_command, observation=obs, command=command)
        if override is not None:
            if np.shape(override.heading_rad) != (len(ids),):
                raise ContractError("override_command returned a command of the wrong batch size")
            command = override
        old_position = pose.position
        state = actuator.apply(command, ids)
        new_position = state.position if full else state.position.take(ids, axis=0)
        _call(hook.on_step_end, step=step, observation=obs, decision=decision, command=command,
              state=state)

        # bookkeeping, vectorised over the active robots
        moved = new_position - old_position
        distance_units[sel] += np.hypot(moved[:, 0], moved[:, 1])
        _record(table[:, step], sel, obs, actions, command, spec.record_steps)
        for key, value in decision.info.items():  # moth: no info, no cost
            _record_info(info_columns, counters, key, value, step, ids, table.shape[1], batch,
                         spec.record_steps)

        success = _reached(new_position, area, spec.success_radius_units)
        inside = area.contains(new_position)
        last = step + 1 >= spec.max_steps
        if not last and not _any(success) and _all(inside):
            continue
        # success first, then leaving the map; an episode still inside at the limit timed out
        ended = np.ones(len(ids), bool) if last else success | ~inside
        ended_ids, ids = ids[ended], ids[~ended]
        outcomes = np.where(success[ended], _SUCCESS, np.where(inside[ended], _TIMEOUT,
                                                                _OUT_OF_BOUNDS))
        last_row = np.full((len(ended_ids), len(names)), np.nan)  # the final position only
        last_row[:, :2] = new_position[ended]
        table[ended_ids, step + 1] = last_row
        finished = _trial_results(ended_ids, step + 1, table, names, info_columns, trial_ids,
                                  outcomes, distance_units, counters, spec, area)
        hook.on_episode_end(results=finished)
        results.extend(finished)
        if not len(ids):
            break
    return sorted(results, key=lambda r: r.trial)


def _any(mask: np.ndarray) -> bool:
    # count_nonzero is a direct C call, a third of the cost of ndarray.any() per step
    return np.count_nonzero(mask) > 0


def _all(mask: np.ndarray) -> bool:
    return np.count_nonzero(mask) == len(mask)


#: outcome codes of run_batch's bookkeeping (integer arrays are cheaper than object ones)
_OUTCOMES = (Outcome.SUCCESS, Outcome.OUT_OF_BOUNDS, Outcome.TIMEOUT)
_SUCCESS, _OUT_OF_BOUNDS, _TIMEOUT = 0, 1, 2


def _reached(position: np.ndarray, area: Any, radius: float) -> np.ndarray:
    """Mask of the positions (B, 2) within ``radius`` of the source: hypot(dx, dy) ≤ radius.

    hypot is among the costliest calls of a step; since hypot(dx, dy) ≥ |dx| (also as
    computed), it is evaluated only for the robots with |dx| ≤ radius, usually few.
    """
    dx = position[:, 0] - area.source_x
    near = np.abs(dx) <= radius
    if not _any(near):
        return near
    reached = np.zeros_like(near)
    reached[near] = np.hypot(dx[near], position[near, 1] - area.source_y) <= radius
    return reached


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
                   counters: Mapping[str, np.ndarray], spec: EpisodeSpec,
                   area: Any) -> list[TrialResult]:
    """The results of the robots ``ended_ids``, which all ended after ``n`` steps, with
    ``outcomes`` (codes into _OUTCOMES).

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
            counters={k: c[e] for k, c in counts.items()}, decisions=decisions))
    return results
