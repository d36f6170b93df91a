"""One lockstep step, written once: sense → encode → retrieve → decide → veto → act → terminate.

The evaluation loop (:func:`oslkit.loop.run_batch`) and the reinforcement-learning environment
(:class:`oslkit_plugins.dqn.env.VectorOSLEnv`) both advance their robots through
:meth:`Stepper.step`, so the ``override_command`` veto (a geofence, an e-stop) and every observer
act on a robot whichever of them drives it. The loop lets the configured policy decide; the RL
environment passes the agent's actions in.

Per step, for the active robots ``ids`` of the batch:

1. ``on_step_start``; a paced platform (a real clock) waits for the step's time (and the
   step's ``overrun`` and ``decision_latency_s`` are recorded);
2. **sense**: every sensor's channels, merged into one :class:`~oslkit.types.Observation`
   (or the observation the caller already sensed);
3. the policy ``observe``\\ s it (every step, also between decisions);
4. **decide**, every ``decision_period_steps``: encode → retrieve → ``policy.decide`` (or take
   the caller's actions); in between, each robot holds its last action, its heading following
   the current wind (Eq. 4);
5. the action becomes a command (:func:`oslkit.motion.command_for`), which the
   ``override_command`` veto may replace;
6. **act**: the actuator moves the robots; ``on_step_end``;
7. **terminate**: which robots reached the source, which are still inside the map.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .errors import OslkitError
from .interfaces import (Actuator, Encoder, Platform, Policy, Retriever, Sensor, World)
from .motion import command_for
from .types import ActionSet, Command, Decision, Observation, RobotState

__all__ = ["ContractError", "REQUIRED_CHANNELS", "StepResult", "Stepper", "call_hook"]

#: Channels the configured sensors must provide between them.
REQUIRED_CHANNELS = ("concentration", "concentration_norm", "wind_u", "wind_v")


class ContractError(OslkitError):
    """A component returned something its interface does not allow (a plugin bug)."""


@dataclass(slots=True)  # not frozen: a frozen __init__ costs ~3× more, once per step
class StepResult:
    """What one step did, for the active robots (arrays of length ``len(ids)``).

    Attributes:
        obs: what they sensed. decision: the policy's (or caller's) decision, or the held one.
        actions: the integer actions executed. command: heading and speed, after any veto.
        old_position, new_position: (n, 2) map units, before and after the move.
        state: the whole batch after the move.
        success: within the success radius of the source. inside: still inside the map.
    """

    obs: Observation
    decision: Decision
    actions: np.ndarray
    command: Command
    old_position: np.ndarray
    new_position: np.ndarray
    state: RobotState
    success: np.ndarray
    inside: np.ndarray


class _NoHook:
    """A hook caller without implementations."""

    def __call__(self, **kwargs: Any) -> None:
        return None

    def get_hookimpls(self) -> list:
        return []


class NoHooks:
    """Stands in for ``pm.hook`` when a batch runs without a plugin manager."""

    def __getattr__(self, name: str) -> Any:
        return _NoHook()


def call_hook(caller: Any, **kwargs: Any) -> Any:
    """``caller(**kwargs)``, skipped (returning None, as pluggy would) while no plugin implements
    the hook: a pluggy call costs microseconds even then, and a step makes three."""
    impls = getattr(caller, "get_hookimpls", None)
    if impls is not None and not impls():
        return None
    return caller(**kwargs)


def check_decision(decision: Decision, n: int, policy: Any) -> np.ndarray:
    """The decision's actions, checked against the contract: (n,) integers of its action set."""
    actions = np.asarray(decision.actions)
    name = getattr(policy, "name", "?")
    if actions.shape != (n,) or actions.dtype.kind not in "iu":
        raise ContractError(f"policy {name!r} returned actions of shape {actions.shape} "
                            f"and dtype {actions.dtype}; expected ({n},) integers")
    n_actions = decision.action_set.n
    if n and (np.minimum.reduce(actions) < 0 or np.maximum.reduce(actions) >= n_actions):
        raise ContractError(f"policy {name!r} returned action ids outside 0…{n_actions - 1} "
                            f"({', '.join(decision.action_set.labels)}): {np.unique(actions)}")
    return actions


def any_set(mask: np.ndarray) -> bool:
    """``mask.any()``; count_nonzero is a direct C call, a third of its cost per step."""
    return np.count_nonzero(mask) > 0


def all_set(mask: np.ndarray) -> bool:
    """``mask.all()``, the same way."""
    return np.count_nonzero(mask) == len(mask)


def reached(position: np.ndarray, area: Any, radius: float) -> np.ndarray:
    """Mask of the positions (B, 2) within ``radius`` of the source: hypot(dx, dy) ≤ radius.

    hypot is among the costliest calls of a step; since hypot(dx, dy) ≥ |dx| (also as
    computed), it is evaluated only for the robots with |dx| ≤ radius, usually few.
    """
    dx = position[:, 0] - area.source_x
    near = np.abs(dx) <= radius
    if not any_set(near):
        return near
    out = np.zeros_like(near)
    out[near] = np.hypot(dx[near], position[near, 1] - area.source_y) <= radius
    return out


def _timed(decision: Decision, latency_s: float, late: bool | None, n: int,
           decided: bool) -> Decision:
    """``decision`` with the real-time records of a paced platform added to its info:
    ``decision_latency_s`` (encode → retrieve → decide, wall seconds; on decision steps) and
    ``overrun`` (the step started late; counted per trial in trials.csv)."""
    info = dict(decision.info)
    if decided:
        info["decision_latency_s"] = np.full(n, latency_s)
    if late is not None:
        info["overrun"] = np.full(n, bool(late))
    return Decision(decision.actions, decision.action_set, info)


class Stepper:
    """Advances a batch of robots one lockstep step at a time.

    Args:
        sensors, actuator, world, platform: the run's components.
        spec: the episode spec (:class:`oslkit.loop.EpisodeSpec`): motion rule, success radius,
            decision period.
        hook: ``pm.hook`` of a plugin manager (observers and the veto), or None.
        policy, encoder, retriever: the deciding stages; None when the caller passes actions
            to :meth:`step` (the RL environment's agent decides).
    """

    def __init__(self, *, sensors: Mapping[str, Sensor], actuator: Actuator, world: World,
                 platform: Platform, spec: Any, hook: Any = None, policy: Policy | None = None,
                 encoder: Encoder | None = None, retriever: Retriever | None = None) -> None:
        self.sensors = list(sensors.values())
        self.actuator, self.world, self.platform, self.spec = actuator, world, platform, spec
        self.hook = hook if hook is not None else NoHooks()
        # the three per-step hook callers, looked up once per batch rather than every step
        self._on_step_start = self.hook.on_step_start
        self._override_command = self.hook.override_command
        self._on_step_end = self.hook.on_step_end
        self.policy, self.encoder, self.retriever = policy, encoder, retriever
        self.area = world.area
        self.period = int(spec.decision_period_steps)
        # policies that do not override observe() cost nothing for it
        self._observes = policy is not None and type(policy).observe is not Policy.observe
        self._paced = bool(getattr(platform, "paced", False))
        self.batch = 0
        self.state: RobotState | None = None

    @classmethod
    def for_pipeline(cls, pipeline: Any, spec: Any, hook: Any = None) -> "Stepper":
        """A stepper that lets the pipeline's policy decide."""
        return cls(sensors=pipeline.sensors, actuator=pipeline.actuator, world=pipeline.world,
                   platform=pipeline.platform, spec=spec, hook=hook, policy=pipeline.policy,
                   encoder=pipeline.encoder, retriever=pipeline.retriever)

    # ------------------------------------------------------------------ episodes
    def reset(self, start: np.ndarray, heading_rad: np.ndarray) -> RobotState:
        """Start a batch of episodes at the start poses (sensors, policy and actuator reset)."""
        self.batch = len(start)
        for sensor in self.sensors:
            sensor.reset(self.batch)
        if self.policy is not None:
            self.policy.reset(self.batch)
        self.state = self.actuator.reset(np.asarray(start, dtype=np.float64),
                                         np.asarray(heading_rad, dtype=np.float64))
        self._held = np.zeros(self.batch, dtype=np.int64)  # each robot's last action
        self._held_set: ActionSet | None = self.policy.action_set if self.policy else None
        return self.state

    def place(self, position: np.ndarray, heading_rad: np.ndarray) -> RobotState:
        """Move robots to new poses without resetting sensors or policy (auto-reset rows)."""
        self.state = self.actuator.reset(position, heading_rad)
        return self.state

    def sense(self, pose: RobotState, step: int, ids: np.ndarray) -> Observation:
        """Every sensor's channels for the robots ``ids`` at poses ``pose``, as one Observation."""
        channels: dict[str, np.ndarray] = {}
        for sensor in self.sensors:
            channels.update(sensor.read(pose, step, ids))
        return Observation(step=step, time_s=self.platform.time_s(step), agent_ids=ids,
                           position=pose.position, heading_rad=pose.heading_rad,
                           concentration=channels["concentration"],
                           concentration_norm=channels["concentration_norm"],
                           wind_u=channels["wind_u"], wind_v=channels["wind_v"], channels=channels)

    # ------------------------------------------------------------------ the step
    def step(self, step: int, ids: np.ndarray, *, obs: Observation | None = None,
             actions: np.ndarray | None = None, action_set: ActionSet | None = None) -> StepResult:
        """One step of the robots ``ids`` (ascending). ``obs``: what they sensed, if the caller
        sensed already; ``actions`` (with ``action_set``): the caller's decision, else the
        policy's."""
        full = len(ids) == self.batch
        state = self.state
        call_hook(self._on_step_start, step=step, state=state, agent_ids=ids)
        late = self.platform.wait_for_step(step) if self._paced else None
        if obs is None:
            # take(axis=0): several times faster than fancy indexing for the rows of (B, 2)
            pose = state if full else RobotState(state.position.take(ids, axis=0),
                                                 state.heading_rad[ids])
            obs = self.sense(pose, step, ids)
        if self._observes:
            self.policy.observe(obs)
        if actions is not None:
            decision = Decision(np.asarray(actions), action_set or self._held_set)
            actions = decision.actions
        elif self._paced:
            began = time.perf_counter()
            decision, actions = self._decide(step, obs, ids, full)
            decision = _timed(decision, time.perf_counter() - began, late, len(ids),
                              step % self.period == 0)
        else:
            decision, actions = self._decide(step, obs, ids, full)
        command = command_for(decision, obs, self.spec.motion)
        override = call_hook(self._override_command, observation=obs, command=command)
        if override is not None:
            if np.shape(override.heading_rad) != (len(ids),):
                raise ContractError("override_command returned a command of the wrong batch size")
            command = override
        state = self.state = self.actuator.apply(command, ids)
        new_position = state.position if full else state.position.take(ids, axis=0)
        call_hook(self._on_step_end, step=step, observation=obs, decision=decision,
                  command=command, state=state)
        area = self.area
        return StepResult(obs, decision, actions, command, obs.position, new_position, state,
                          reached(new_position, area, self.spec.success_radius_units),
                          area.contains(new_position))

    def _decide(self, step: int, obs: Observation, ids: np.ndarray,
                full: bool) -> tuple[Decision, np.ndarray]:
        """encode → retrieve → decide every decision period; in between, the held actions."""
        # While every robot is active, index with a slice: cheaper than the fancy index `ids`.
        sel: slice | np.ndarray = slice(None) if full else ids
        if step % self.period == 0:
            encoded = self.encoder.encode(obs)
            retrieved = self.retriever.retrieve(encoded)
            decision = self.policy.decide(obs, encoded, retrieved)
            actions = check_decision(decision, len(ids), self.policy)
            if self.period > 1:
                self._held[sel] = actions
                self._held_set = decision.action_set
            return decision, actions
        actions = self._held[sel] if full else self._held.take(ids)
        return Decision(actions, self._held_set), actions
