"""``noisy_chemical``: a slow, noisy gas sensor (the kind a metal-oxide sensor such as an MQ-3 is).

Each reading is the plume's concentration in the robot's cell and its 8 neighbours, plus Gaussian
noise proportional to the plume's concentration scale, passed through a first-order lag with
time constant τ (y ← y + (1 − e^(−dt/τ))·(x − y)). The lag is per robot, kept in arrays indexed
by ``agent_ids``, so it survives robots leaving the batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from oslkit.interfaces import BuildContext, PlumeSource, Sensor
from oslkit.types import RobotState

__all__ = ["NoisyChemicalConfig", "NoisyChemicalSensor"]


@dataclass
class NoisyChemicalConfig:
    """Noise and response time of the sensor."""

    #: noise standard deviation as a fraction of the plume's concentration scale
    noise_fraction: float = 0.0005
    #: first-order response time constant τ (s); 0 = instantaneous
    time_constant_s: float = 2.0

    def __post_init__(self) -> None:
        if self.noise_fraction < 0:
            raise ValueError(f"noise_fraction must be ≥ 0; got {self.noise_fraction}")
        if self.time_constant_s < 0:
            raise ValueError(f"time_constant_s must be ≥ 0; got {self.time_constant_s}")


class NoisyChemicalSensor(Sensor):
    """Lagged, noisy concentration; the same channels as the built-in ``chemical`` sensor.

    Channels: ``concentration`` (B,), ``neighborhood`` (B, 3, 3) and ``concentration_norm`` (B,),
    the mean of the 9 cells over the plume's concentration scale, clipped to [0, 1].
    """

    Config = NoisyChemicalConfig
    channels = ("concentration", "neighborhood", "concentration_norm")
    requires = ("plume_source",)  # a simulated sensor reads the simulated field

    def __init__(self, config: NoisyChemicalConfig, context: BuildContext) -> None:
        super().__init__(config, context)
        self.plume: PlumeSource = context.component("plume_source")
        self.rng = context.rng
        tau = config.time_constant_s
        self._gain = 1.0 if tau == 0 else 1.0 - math.exp(-context.dt_s / tau)
        self.reset(0)

    def reset(self, batch_size: int) -> None:
        self._level = np.zeros((batch_size, 3, 3))
        self._primed = np.zeros(batch_size, dtype=bool)  # False until a robot's first reading

    def read(self, state: RobotState, step: int, agent_ids: np.ndarray) -> dict[str, np.ndarray]:
        scale = self.plume.concentration_scale
        raw = self.plume.neighborhood(state.position, step)
        if self.config.noise_fraction > 0:
            raw = raw + self.rng.normal(0.0, self.config.noise_fraction * scale, raw.shape)
        raw = np.maximum(raw, 0.0)
        previous = self._level[agent_ids]
        primed = self._primed[agent_ids][:, None, None]
        # the first reading initialises the filter: a sensor switched on in the plume reads it
        level = np.where(primed, previous + self._gain * (raw - previous), raw)
        self._level[agent_ids] = level
        self._primed[agent_ids] = True
        norm = np.clip(level.mean(axis=(1, 2)) / scale, 0.0, 1.0)
        return {"concentration": level[:, 1, 1], "neighborhood": level,
                "concentration_norm": norm}
