"""The geofence: a veto (``override_command``) that ends a trial before its robot reaches a wall.

Enabled with ``episode.geofence_margin_m`` (off by default: in simulation a robot that leaves
the map simply ends ``out_of_bounds``). On a real robot the arena's walls are real: each step the
fence checks where the robot is and where the actuator's motion model says the step's command
would take it (:meth:`oslkit.interfaces.Actuator.predict`); if either lies closer than the margin
to the map's edge, the step is not executed and the trial ends ``out_of_bounds`` with the
reason, through :class:`oslkit.errors.TrialAborted` (the loop stops the robot).
"""

from __future__ import annotations

import numpy as np

from .errors import TrialAborted
from .hookspecs import hookimpl
from .interfaces import Actuator
from .types import Command, Observation, Outcome, RobotState, SearchArea

__all__ = ["Geofence", "fence_area"]


def fence_area(area: SearchArea, margin_m: float) -> SearchArea:
    """``area`` shrunk by ``margin_m`` metres on every side; ValueError if nothing is left."""
    margin = margin_m / area.unit_m
    if margin < 0 or 2 * margin >= min(area.x_max - area.x_min, area.y_max - area.y_min):
        raise ValueError(f"episode.geofence_margin_m={margin_m:g} leaves no room inside the "
                         f"map ({area.describe()}); choose a margin ≥ 0 and smaller than "
                         f"half the map's narrower side")
    return SearchArea(area.x_min + margin, area.x_max - margin, area.y_min + margin,
                      area.y_max - margin, area.source_x, area.source_y, area.unit_m)


class Geofence:
    """Observer plugin: the map shrunk by ``margin_m`` on every side, enforced before each act.

    Args:
        area: the map (``world.area``). margin_m: metres kept from each edge (≥ 0).
        actuator: whose ``predict`` says where a command leads.
    """

    def __init__(self, area: SearchArea, margin_m: float, actuator: Actuator) -> None:
        self.margin_m, self.actuator = margin_m, actuator
        self.fence = fence_area(area, margin_m)

    @hookimpl
    def override_command(self, observation: Observation, command: Command) -> None:
        here = observation.position
        there = self.actuator.predict(RobotState(here, observation.heading_rad), command).position
        outside = ~(self.fence.contains(here) & self.fence.contains(there))
        if not np.count_nonzero(outside):
            return None
        first = int(np.flatnonzero(outside)[0])
        unit = self.fence.unit_m
        raise TrialAborted(
            f"geofence: the robot at ({here[first, 0] * unit:.2f}, {here[first, 1] * unit:.2f}) m "
            f"was heading for ({there[first, 0] * unit:.2f}, {there[first, 1] * unit:.2f}) m, "
            f"within {self.margin_m:g} m of the arena's edge; stopped",
            agent_ids=observation.agent_ids[outside], outcome=Outcome.OUT_OF_BOUNDS)
