"""``moth``: the moth-inspired surge/cast rule, the paper's baseline.

Surge (action 0, upwind) while the concentration exceeds ``threshold``; otherwise cast (across
the wind). This is the reactive surge-cast strategy of moths following a pheromone plume
(Kennedy 1983) as used for robots by Lochmatter & Martinoli (2008) and the paper's Sec. 4.2.

``mode=fixed`` always casts to one side (the paper's rule: action 1, φ = α + 90°). ``mode=alternate``
switches side every time the plume is lost, and optionally every ``sweep_steps`` casting steps,
growing by ``sweep_growth`` (a counter-turning zigzag that widens until it finds the plume).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from oslkit import hookimpl
from oslkit.interfaces import Policy
from oslkit.types import WIND_RELATIVE, Decision, Encoded, Observation, Retrieved

SURGE, CAST, CAST_OTHER = 0, 1, 2


class CastMode(str, Enum):
    fixed = "fixed"
    alternate = "alternate"


@dataclass
class MothConfig:
    #: surge when the concentration exceeds this (concentration units; the wind tunnel's c is
    #: |V| in m/s, whose plume-edge value is about the co-flow speed, 0.5)
    threshold: float = 1.0
    mode: CastMode = CastMode.fixed
    #: +1 casts to α + 90° (the paper's action 1), −1 to α − 90°; in alternate mode, the first side
    cast_side: int = 1
    #: alternate mode: also switch side after this many casting steps (0 = only on plume loss)
    sweep_steps: int = 0
    #: alternate mode: each sweep is this many times longer than the previous one
    sweep_growth: float = 2.0

    def __post_init__(self) -> None:
        if self.cast_side not in (1, -1):
            raise ValueError(f"cast_side must be 1 (α + 90°) or -1 (α − 90°); got {self.cast_side}")
        if self.sweep_steps < 0:
            raise ValueError(f"sweep_steps must be ≥ 0; got {self.sweep_steps}")
        if self.sweep_growth < 1:
            raise ValueError(f"sweep_growth must be ≥ 1; got {self.sweep_growth}")


class MothPolicy(Policy):
    """Surge while c > threshold, else cast; per-robot cast-side memory in alternate mode."""

    Config = MothConfig
    action_set = WIND_RELATIVE

    def reset(self, batch_size: int) -> None:
        self._side = np.full(batch_size, self.config.cast_side, dtype=np.int8)
        self._was_in_plume = np.zeros(batch_size, dtype=bool)
        self._cast_steps = np.zeros(batch_size, dtype=np.int64)
        self._sweep_len = np.full(batch_size, float(self.config.sweep_steps))

    def decide(self, obs: Observation, encoded: Encoded, retrieved: Retrieved) -> Decision:
        in_plume = obs.concentration > self.config.threshold
        if self.config.mode == CastMode.fixed:
            cast = CAST if self.config.cast_side == 1 else CAST_OTHER
            return Decision(np.where(in_plume, SURGE, cast).astype(np.int64, copy=False),
                            WIND_RELATIVE)
        ids = obs.agent_ids
        side = self._side[ids]
        lost = self._was_in_plume[ids] & ~in_plume
        steps = np.where(in_plume, 0, self._cast_steps[ids] + 1)
        sweep = self._sweep_len[ids]
        if self.config.sweep_steps > 0:
            swept = ~in_plume & (steps > sweep)
            sweep = np.where(swept, sweep * self.config.sweep_growth, sweep)
            sweep = np.where(in_plume, float(self.config.sweep_steps), sweep)
            steps = np.where(swept, 1, steps)
            flip = lost | swept
        else:
            flip = lost
        side = np.where(flip, -side, side)
        self._side[ids], self._was_in_plume[ids] = side, in_plume
        self._cast_steps[ids], self._sweep_len[ids] = steps, sweep
        actions = np.where(in_plume, SURGE, np.where(side > 0, CAST, CAST_OTHER))
        return Decision(actions.astype(np.int64), WIND_RELATIVE)


@hookimpl
def register_policies(register):
    register("moth", MothPolicy)
