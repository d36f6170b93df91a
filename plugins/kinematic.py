"""``kinematic``: the simulator's actuator, paper Eq. 5 (the robot turns instantly)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oslkit import hookimpl
from oslkit.interfaces import Actuator
from oslkit.types import Command, RobotState


@dataclass
class KinematicConfig:
    """No settings: the step length is speed · dt_s, converted to map units."""


class KinematicActuator(Actuator):
    """x += v_c·dt·cos φ, y += v_c·dt·sin φ (Eq. 5, with v_c·dt in map units); heading := φ."""

    Config = KinematicConfig

    def __init__(self, config, context) -> None:
        super().__init__(config, context)
        self.unit_m = context.world.area.unit_m
        self.dt_s = context.dt_s

    def reset(self, position: np.ndarray, heading_rad: np.ndarray) -> RobotState:
        self._position = np.array(position, dtype=np.float64)
        self._heading = np.array(heading_rad, dtype=np.float64)
        return self.state

    def apply(self, command: Command, agent_ids: np.ndarray) -> RobotState:
        # New arrays every step: observations and observers keep references to earlier states.
        step = command.speed_mps * (self.dt_s / self.unit_m)
        phi = command.heading_rad
        move = np.empty((len(agent_ids), 2))  # (step·cos φ, step·sin φ), one row per robot
        np.multiply(step, np.cos(phi), out=move[:, 0])
        np.multiply(step, np.sin(phi), out=move[:, 1])
        heading = self._heading.copy()
        if len(agent_ids) == len(self._position):
            position = self._position + move
            heading[:] = phi
        else:
            position = self._position.copy()
            # take + assignment: fancy in-place addition on rows is several times slower
            position[agent_ids] = self._position.take(agent_ids, axis=0) + move
            heading[agent_ids] = phi
        self._position, self._heading = position, heading
        return RobotState(position, heading)

    @property
    def state(self) -> RobotState:
        return RobotState(self._position, self._heading)


@hookimpl
def register_actuators(register):
    register("kinematic", KinematicActuator)
