"""From an action to a command: heading (paper Eq. 4) and speed (Eqs. 3 and 7).

The same functions drive the simulator and the real robot; an actuator only executes the
resulting :class:`~oslkit.types.Command`.
"""

from __future__ import annotations

import numpy as np

from typing import Any

from .config import MotionConfig, SpeedRule
from .types import ActionSet, Command, Decision, Observation, RobotState

__all__ = ["MotionModel", "command_for", "speed_for"]


def speed_for(obs: Observation, motion: MotionConfig) -> np.ndarray:
    """Commanded linear speed (B,) in m/s.

    * adaptive (Eq. 3): v_c = v · max(min_fraction, 1 − c_norm), c_norm over the robot's cell
      and its 8 neighbours, so the robot slows down as the plume gets denser near the source;
    * fixed: v_c = v;
    * threshold (Eq. 7, the real-robot rule): v if c ≥ threshold, else ``low_speed_mps``.
    """
    v = motion.speed_mps
    if motion.speed_rule == SpeedRule.adaptive:
        return v * np.maximum(motion.min_speed_fraction, 1.0 - obs.concentration_norm)
    if motion.speed_rule == SpeedRule.threshold:
        return np.where(obs.concentration >= motion.concentration_threshold, v,
                        motion.low_speed_mps)
    return np.full(obs.batch_size, v)


def command_for(decision: Decision, obs: Observation, motion: MotionConfig) -> Command:
    """The command of a decision: heading φ from the action set (for the wind-relative actions
    φ = α + 180° to surge, α + 90° to cast, α the direction the wind blows toward) and the
    speed rule. Where the anemometer reports no wind (NaN), the robot keeps its heading."""
    action_set = decision.action_set
    heading = action_set.headings(decision.actions, obs.wind_direction_rad)
    heading = np.where(np.isnan(heading), obs.heading_rad, heading)
    speed = action_set.scale_speed(decision.actions, speed_for(obs, motion))
    return Command(heading_rad=heading, speed_mps=speed)


class MotionModel:
    """Where actions would take robots in one decision period, without moving anything.

    A model-based policy gets it from its build context (``context.motion``) and asks it, for
    the robots in an observation, where each candidate action would land: the run's own motion
    rule (:func:`command_for`: heading Eq. 4, speed Eqs. 3/7, the action set's speed factors)
    and the actuator's own kinematics (:meth:`oslkit.interfaces.Actuator.predict`: a straight
    line for ``kinematic``, turn-rate-limited arcs for ``unicycle``), held for
    ``period_steps`` steps under the wind and concentration of the observation.
    """

    def __init__(self, actuator: Any, motion: MotionConfig, period_steps: int = 1) -> None:
        self.actuator, self.motion, self.period_steps = actuator, motion, int(period_steps)

    def command(self, obs: Observation, actions: np.ndarray, action_set: ActionSet) -> Command:
        """The command the loop would execute for ``actions``."""
        return command_for(Decision(np.asarray(actions), action_set), obs, self.motion)

    def predict(self, obs: Observation, actions: np.ndarray, action_set: ActionSet,
                steps: int | None = None) -> RobotState:
        """The poses of the robots of ``obs`` after ``steps`` (default: one decision period)
        steps of ``actions`` (B,)."""
        command = self.command(obs, actions, action_set)
        return self.actuator.predict(RobotState(obs.position, obs.heading_rad), command,
                                     self.period_steps if steps is None else int(steps))
