"""The episode loop: a batch of episodes in lockstep, one :class:`~oslkit.stepper.Stepper`
step at a time, until every robot has ended.

Every stage is a plain method call on the one configured component, with arrays that have a
leading batch axis. Robots whose episode ended drop out of the active set (so an LLM is never
asked about a finished robot); the rest go on. There is no per-robot Python loop on the hot
path: per-robot work happens only once, when an episode ends (:mod:`oslkit.bookkeeping`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .bookkeeping import STEP_COLUMNS, EpisodeBook
from .config import MotionConfig
from .errors import TrialAborted
from .interfaces import (Actuator, Encoder, LLMBackend, Platform, Policy, PlumeSource, Retriever,
                         Sensor, World)
from .kinds import component_kinds
from .records import TrialResult
from .stepper import REQUIRED_CHANNELS, ContractError, NoHooks, Stepper, all_set, any_set

__all__ = ["ContractError", "EpisodeSpec", "Pipeline", "REQUIRED_CHANNELS", "STEP_COLUMNS",
           "run_batch"]

log = logging.getLogger(__name__)


@dataclass
class Pipeline:
    """The configured components of a run: one attribute per kind of the kinds table
    (:data:`oslkit.kinds.KINDS`), ``sensors`` by slot key."""

    plume_source: PlumeSource
    world: World
    platform: Platform
    sensors: Mapping[str, Sensor]
    actuator: Actuator
    encoder: Encoder
    retriever: Retriever
    policy: Policy
    llm_backend: LLMBackend | None = None

    def components(self) -> dict[str, Any]:
        """Every component by slot, in the kinds table's order."""
        out: dict[str, Any] = {}
        for row in component_kinds():
            if row.many:
                out.update({f"{row.slot}.{k}": c for k, c in getattr(self, row.slot).items()})
            else:
                out[row.name] = getattr(self, row.name)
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


def run_batch(pipeline: Pipeline, spec: EpisodeSpec, start: np.ndarray, heading_rad: np.ndarray,
              trial_ids: np.ndarray, hook: Any = None) -> list[TrialResult]:
    """Run one batch of episodes to the end; return their results ordered by trial id.

    Args:
        start: (B, 2) start positions in map units. heading_rad: (B,) start headings.
        trial_ids: (B,) trial numbers reported in the results.
        hook: ``pm.hook`` of a plugin manager (observer and veto hooks), or None.

    Each step is :meth:`oslkit.stepper.Stepper.step`; robots whose episode ended leave the
    active set. ``on_episode_end`` is called at the step each episode ends, so a recorder can
    write it before the rest of the batch finishes; a KeyboardInterrupt leaves those trials
    written. A :class:`~oslkit.errors.TrialAborted` raised during a step ends the robots it
    names there (a stale sensor, the operator's abort key, a geofence), and the batch goes on.
    """
    hook = hook if hook is not None else NoHooks()
    stepper = Stepper.for_pipeline(pipeline, spec, hook)
    state = stepper.reset(start, heading_rad)
    hook.on_episode_start(trial_ids=np.asarray(trial_ids), state=state)
    book = EpisodeBook(spec, stepper.area, trial_ids)
    ids = np.arange(len(start))  # the active robots, ascending
    results: list[TrialResult] = []
    step = 0
    while step < spec.max_steps:
        try:
            out = stepper.step(step, ids)
        except TrialAborted as abort:
            finished, ids = _abort(abort, book, stepper, step, ids)
        else:
            book.record(step, ids, out)
            last = step + 1 >= spec.max_steps
            step += 1
            if not last and not any_set(out.success) and all_set(out.inside):
                continue
            finished, ids = book.finish(step - 1, ids, out, last)
        hook.on_episode_end(results=finished)
        results.extend(finished)
        if not len(ids):
            break
    stepper.actuator.stop()  # a real robot halts where its episode ended, not later
    return sorted(results, key=lambda r: r.trial)


def _abort(abort: TrialAborted, book: EpisodeBook, stepper: Stepper, step: int,
           ids: np.ndarray) -> tuple[list[TrialResult], np.ndarray]:
    """End the robots a :class:`~oslkit.errors.TrialAborted` names at step ``step`` (the others
    repeat the step; when none is left, the batch ends and run_batch stops the actuator)."""
    named = ids if abort.agent_ids is None else np.asarray(abort.agent_ids, dtype=np.int64)
    unknown = np.setdiff1d(named, ids)
    if len(unknown):
        raise ContractError(f"TrialAborted named robots {unknown.tolist()}, which are not "
                            f"active in this batch (active: {ids.tolist()})") from abort
    finished, active = book.abort(step, ids, named, stepper.state.position, abort.outcome,
                                  abort.reason)
    for r in finished:
        log.warning("trial %d %s at step %d: %s", r.trial, abort.outcome.value, step,
                    abort.reason)
    return finished, active
