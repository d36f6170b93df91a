"""``geofence``: an opt-in safety monitor (geofence and speed clamp) through ``override_command``.

A veto hook in an installed plugin is called in *every* run of everyone who installs it, so this
one does nothing unless the run's config asks for it. The request is a component: add the
``geofence`` sensor to the run, and its typed, validated config holds the limits::

    python -m oslkit +sensor@sensors.fence=geofence sensors.fence.margin=5 \\
        sensors.fence.max_speed_mps=0.03

The sensor reports ``fence_margin`` (map units to the nearest fence edge; negative outside). At
``on_run_start`` the hooks below look for a built :class:`GeofenceSensor` among the run's
components and, only if there is one, ``override_command`` applies its limits: the speed is
clamped to ``max_speed_mps`` and a step that would cross the fence is cut at the fence (the robot
slides along it). A run without the sensor is untouched, and ``override_command`` returns None
whenever the proposed command already respects the limits, so other vetoes still get their turn.

The fence is the plume source's search area shrunk by ``margin`` on every side, so with the
monitor on a robot never leaves the area (no ``out_of_bounds`` outcome).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from oslkit import hookimpl
from oslkit.interfaces import BuildContext, Sensor
from oslkit.records import RunInfo, TrialResult
from oslkit.types import Command, Observation, RobotState

__all__ = ["GeofenceConfig", "GeofenceMonitor", "GeofenceSensor", "monitor"]

log = logging.getLogger(__name__)


@dataclass
class GeofenceConfig:
    """Limits the monitor enforces while this sensor is part of the run."""

    #: the fence lies this many map units inside each edge of the search area (0 = the edges)
    margin: float = 0.0
    #: the highest commanded speed let through (m/s); 0 = no speed limit
    max_speed_mps: float = 0.0

    def __post_init__(self) -> None:
        if self.margin < 0:
            raise ValueError(f"margin must be ≥ 0 map units; got {self.margin}")
        if self.max_speed_mps < 0:
            raise ValueError(f"max_speed_mps must be ≥ 0 (0 = no limit); got {self.max_speed_mps}")


class GeofenceSensor(Sensor):
    """Distance to the fence (``fence_margin``), and the limits the veto hook applies."""

    Config = GeofenceConfig
    channels = ("fence_margin",)

    def __init__(self, config: GeofenceConfig, context: BuildContext) -> None:
        super().__init__(config, context)
        area = context.world.area
        m = config.margin
        self.low = np.array([area.x_min + m, area.y_min + m])
        self.high = np.array([area.x_max - m, area.y_max - m])
        if np.any(self.low > self.high):
            raise ValueError(f"margin {m} leaves no room inside the search area "
                             f"({area.describe()})")
        if not np.all((self.low <= area.source) & (area.source <= self.high)):
            log.warning("the geofence (margin %g) excludes the source at %s; robots can only "
                        "reach it from within the success radius", m, area.source.tolist())
        self.unit_m = area.unit_m
        self.dt_s = context.dt_s

    def read(self, state: RobotState, step: int, agent_ids: np.ndarray) -> dict[str, np.ndarray]:
        p = state.position
        margin = np.minimum(p - self.low, self.high - p).min(axis=1)
        return {"fence_margin": margin}

    def limit(self, observation: Observation, command: Command) -> Command | None:
        """The command with the speed clamped and each step cut at the fence, or None when the
        command already keeps within the limits."""
        speed = np.asarray(command.speed_mps, dtype=np.float64)
        heading = np.asarray(command.heading_rad, dtype=np.float64)
        if self.config.max_speed_mps > 0:
            speed = np.minimum(speed, self.config.max_speed_mps)
        reach = speed * (self.dt_s / self.unit_m)  # step length, map units
        pos = observation.position
        target = pos + reach[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        inside = np.clip(target, self.low, self.high)
        cut = np.any(inside != target, axis=1)
        clamped = speed < command.speed_mps
        if not (cut.any() or clamped.any()):
            return None
        move = inside - pos
        length = np.hypot(move[:, 0], move[:, 1])
        # a robot outside the fence walks back towards it, no faster than it was allowed to go
        length_ok = np.minimum(length, reach)
        new_heading = np.where(cut & (length > 0), np.arctan2(move[:, 1], move[:, 0]), heading)
        new_speed = np.where(cut, length_ok * (self.unit_m / self.dt_s), speed)
        return Command(heading_rad=new_heading, speed_mps=new_speed)


class GeofenceMonitor:
    """The plugin object (the entry point names :data:`monitor`): registers the sensor, and is
    active only between ``on_run_start`` and ``on_run_end`` of a run that has a geofence sensor.
    oslkit runs one session at a time per process, so one set of active fences suffices."""

    def __init__(self) -> None:
        self.fences: list[GeofenceSensor] = []

    @hookimpl
    def register_sensors(self, register) -> None:
        register("geofence", GeofenceSensor)

    @hookimpl
    def on_run_start(self, run: RunInfo) -> None:
        self.fences = [c for c in run.components.values() if isinstance(c, GeofenceSensor)]
        for fence in self.fences:
            log.info("geofence on: x %g…%g, y %g…%g, max speed %s", fence.low[0], fence.high[0],
                     fence.low[1], fence.high[1],
                     f"{fence.config.max_speed_mps:g} m/s" if fence.config.max_speed_mps else "none")

    @hookimpl
    def override_command(self, observation: Observation, command: Command) -> Command | None:
        result = None
        for fence in self.fences:  # several fences: each limits what the previous let through
            limited = fence.limit(observation, command if result is None else result)
            result = limited if limited is not None else result
        return result

    @hookimpl
    def on_run_end(self, run: RunInfo, results: Sequence[TrialResult], interrupted: bool) -> None:
        self.fences = []


#: the plugin object the ``oslkit_example_geofence`` entry point loads
monitor = GeofenceMonitor()
