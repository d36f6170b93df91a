"""From an action to a command: heading (paper Eq. 4) and speed (Eqs. 3 and 7).

The same functions drive the simulator and the real robot; an actuator only executes the
resulting :class:`~oslkit.types.Command`.
"""

from __future__ import annotations

import numpy as np

from .config import MotionConfig, SpeedRule
from .types import Command, Decision, Observation

__all__ = ["command_for", "speed_for"]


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
    heading = decision.action_set.headings(decision.actions, obs.wind_direction_rad)
    heading = np.where(np.isnan(heading), obs.heading_rad, heading)
    return Command(heading_rad=heading, speed_mps=speed_for(obs, motion))
