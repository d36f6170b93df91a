"""The robot's sensor maths, shared by the simulated models and the real serial sensors.

One implementation for both, so that a simulated run and a bench or robot run turn readings
into channels the same way (the simulated ``mq3``/``windsonic`` in :mod:`.sensor_models`, the
real ``mq3_serial``/``windsonic_serial`` in :mod:`.serial_sensors`):

* :func:`counts_to_concentration`: MQ-3 ADC counts → ``concentration`` (counts above the
  clean-air baseline) and ``concentration_norm``;
* :func:`sensor_from_deg` / :func:`world_wind_from_sensor`: the WindSonic's frame (the
  direction the wind comes *from*, clockwise from its North mark) ↔ the arena's frame (the
  direction the wind blows *toward*, counter-clockwise from +x, as the loop's α);
* :class:`VelocityEstimator` and :func:`apparent_wind` / :func:`true_wind`: the robot's own
  motion, added to the air it feels (simulation) or removed from what it measured (real).

Mounting offset: the angle from the robot's forward axis to the WindSonic's North mark,
clockwise seen from above (the instrument's own sense of rotation); 0 when the mark points
forward, 90 when it points to the robot's right (starboard).
"""

from __future__ import annotations

import numpy as np

__all__ = ["VelocityEstimator", "apparent_wind", "counts_to_concentration", "sensor_from_deg",
           "true_wind", "world_wind_from_sensor"]


def counts_to_concentration(counts: np.ndarray, baseline_counts: float,
                            full_scale_counts: float) -> tuple[np.ndarray, np.ndarray]:
    """(concentration, concentration_norm): counts above the baseline (≥ 0), and that over the
    full scale, clipped to [0, 1] (paper Eq. 3 for a point sensor)."""
    above = np.maximum(counts - baseline_counts, 0.0)
    return above, np.clip(above / full_scale_counts, 0.0, 1.0)


def sensor_from_deg(toward_rad: np.ndarray, heading_rad: np.ndarray,
                    mount_offset_deg: float = 0.0) -> np.ndarray:
    """The direction an instrument on the robot reports for a world-frame wind blowing toward
    ``toward_rad``: where it comes from, degrees clockwise from the North mark, unwrapped
    (reduce modulo 360 after quantising)."""
    from_forward = np.rad2deg(heading_rad - toward_rad) + 180.0
    return from_forward - mount_offset_deg if mount_offset_deg else from_forward


def world_wind_from_sensor(speed_mps: np.ndarray, from_deg: np.ndarray, heading_rad: np.ndarray,
                           mount_offset_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) in the world frame (m/s) from the instrument's speed and direction (wind from,
    degrees clockwise from the North mark) on a robot heading ``heading_rad``."""
    from_forward = from_deg + mount_offset_deg if mount_offset_deg else from_deg
    toward = heading_rad - np.deg2rad(from_forward - 180.0)
    return speed_mps * np.cos(toward), speed_mps * np.sin(toward)


def apparent_wind(wind_uv: np.ndarray, robot_velocity: np.ndarray) -> np.ndarray:
    """What a sensor moving with the robot feels: the air's velocity relative to it."""
    return wind_uv - robot_velocity


def true_wind(measured_uv: np.ndarray, robot_velocity: np.ndarray) -> np.ndarray:
    """The air's velocity over the ground, from what a sensor moving with the robot measured
    (the inverse of :func:`apparent_wind`)."""
    return measured_uv + robot_velocity


class VelocityEstimator:
    """Each robot's velocity (m/s) from its displacement since the previous reading over dt:
    zero at the first reading after :meth:`reset` (the robot starts at rest)."""

    def __init__(self, dt_s: float, unit_m: float) -> None:
        self.dt_s = dt_s
        self.unit_m = unit_m
        self._last = np.zeros((0, 2))

    def reset(self, batch_size: int) -> None:
        self._last = np.full((batch_size, 2), np.nan)  # no previous position: at rest

    def __call__(self, position: np.ndarray, agent_ids: np.ndarray) -> np.ndarray:
        """(B, 2) m/s for the robots ``agent_ids`` now at ``position`` (B, 2) map units."""
        if len(self._last) <= (int(np.max(agent_ids)) if len(agent_ids) else -1):
            self.reset(int(np.max(agent_ids)) + 1)
        last = self._last[agent_ids]
        self._last[agent_ids] = position
        vel = (position - last) * (self.unit_m / self.dt_s)
        return np.where(np.isnan(vel), 0.0, vel)
