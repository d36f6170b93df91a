"""Worlds and the simulated platform.

* ``world=plume`` (the default): the world of the configured plume source — its area, true
  source, units, description and time-averaged concentration map. Every simulated run.
* ``world=map``: a fixed map from config, for a setup with no simulated field (the real arena,
  where sensors read a robot's topics): ``world=map plume_source=none world.x_max=820 …``.
* ``platform=sim``: the simulation's clock, one step every ``dt_s``; it never waits.
* ``plume_source=none``: no simulated field. A component that reads the field (a simulated
  sensor) requires ``plume_source``, so this is refused at startup, naming that component.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oslkit import hookimpl
from oslkit.errors import ConfigError
from oslkit.interfaces import Platform, PlumeMapConfig, PlumeSource, PlumeSourceWorld, World
from oslkit.types import SearchArea

__all__ = ["MapWorld", "NonePlumeSource", "SimPlatform"]


@dataclass
class MapConfig(PlumeMapConfig):
    """The map's area, source and units (map units; see PlumeMapConfig) and ``environment``,
    the setup in words. ``flip`` mirrors it across the x-axis; ``seed`` is unused."""

    environment: str = "an indoor arena"


class MapWorld(World):
    """A fixed map with no field: the search area, the true source and units from config."""

    Config = MapConfig

    def __init__(self, config: MapConfig, context) -> None:
        super().__init__(config, context)
        self._area = config.search_area()

    @property
    def area(self) -> SearchArea:
        return self._area

    @property
    def environment(self) -> str:
        return self.config.environment or "an indoor arena"


@dataclass
class SimConfig:
    """No settings: one step lasts ``dt_s`` of simulated time."""


class SimPlatform(Platform):
    """The simulation: step k happens at k · dt_s, and nothing waits for a clock."""

    Config = SimConfig

    def __init__(self, config, context) -> None:
        super().__init__(config, context)
        self.dt_s = context.dt_s

    def time_s(self, step: int) -> float:
        return step * self.dt_s


@dataclass
class NonePlumeConfig:
    """No simulated field. ``flip`` is accepted (false) so that an experiment written for a
    map composes on a real robot (``+experiment=arena_3shot +setup=turtlebot3``); a real room
    cannot be mirrored, so true is refused."""

    flip: bool = False

    def __post_init__(self) -> None:
        if self.flip:
            raise ValueError("plume_source=none has no field to mirror: flip=true needs a "
                             "simulated plume source; on a robot, describe the mirrored room "
                             "in its arena file")


class NonePlumeSource(PlumeSource):
    """No simulated field (a real robot's sensors read the world itself). Anything that reads
    the field requires ``plume_source`` and is refused at startup; reaching it anyway is a
    configuration mistake, reported as one."""

    Config = NonePlumeConfig
    environment_description = "the real world"

    def _missing(self, what: str):
        raise ConfigError(f"plume_source=none has no {what}: the component that asked reads a "
                          f"simulated field; choose a plume source (e.g. plume_source=windtunnel) "
                          f"or sensors that read a robot")

    @property
    def area(self) -> SearchArea:
        return self._missing("area (set world=map with the map's area and source)")

    @property
    def concentration_scale(self) -> float:
        return self._missing("concentration scale")

    def concentration(self, xy: np.ndarray, step: int) -> np.ndarray:
        return self._missing("concentration")

    def wind(self, xy: np.ndarray, step: int) -> np.ndarray:
        return self._missing("wind")


@hookimpl
def register_worlds(register):
    register("plume", PlumeSourceWorld)  # the plume source's map: every simulated run
    register("map", MapWorld)


@hookimpl
def register_platforms(register):
    register("sim", SimPlatform)


@hookimpl
def register_plume_sources(register):
    register("none", NonePlumeSource)
