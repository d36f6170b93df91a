"""``zigzag``: surge while in the plume, otherwise zigzag across the wind.

Every time a robot loses the plume (and when it starts outside it) it begins a zigzag centred on
where it lost it: a half leg of ``leg_steps / 2`` steps to one side, then full legs of
``leg_steps`` steps, alternating sides, each ``leg_growth`` times longer than the last. The first
side alternates from one loss to the next. The legs may be tilted upwind by ``cast_angle_deg``
(0 = straight across the wind, the paper's cast), which shows a policy bringing its own
:class:`~oslkit.types.ActionSet`.

All per-robot state lives in arrays indexed by ``obs.agent_ids``: one decision for the whole
batch is a handful of ``np.where`` calls, with no per-robot Python loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from oslkit.interfaces import BuildContext, Policy
from oslkit.types import WIND_RELATIVE, ActionSet, Decision, Encoded, Observation, Retrieved

__all__ = ["ZigzagConfig", "ZigzagPolicy", "zigzag_actions"]

SURGE, ZIG, ZAG = 0, 1, 2


@dataclass
class ZigzagConfig:
    """Settings of the zigzag policy."""

    #: in the plume when c_norm (the sensor's normalised concentration, 0…1) reaches this
    threshold: float = 0.001
    #: steps of one full zigzag leg (the first leg after a loss is half as long)
    leg_steps: int = 8
    #: each leg is this many times longer than the previous one (1 = constant width)
    leg_growth: float = 1.25
    #: tilt of the legs towards upwind, degrees (0 = across the wind)
    cast_angle_deg: float = 0.0
    #: the side of the very first leg: +1 = α + 90° (left of the wind), −1 = α − 90°
    first_side: int = 1

    def __post_init__(self) -> None:
        if not 0 <= self.threshold < 1:
            raise ValueError(f"threshold must be in [0, 1) (it is compared with c_norm); "
                             f"got {self.threshold}")
        if self.leg_steps < 1:
            raise ValueError(f"leg_steps must be ≥ 1; got {self.leg_steps}")
        if self.leg_growth < 1:
            raise ValueError(f"leg_growth must be ≥ 1; got {self.leg_growth}")
        if not 0 <= self.cast_angle_deg < 90:
            raise ValueError(f"cast_angle_deg must be in [0, 90); got {self.cast_angle_deg}")
        if self.first_side not in (1, -1):
            raise ValueError(f"first_side must be 1 or -1; got {self.first_side}")


def zigzag_actions(cast_angle_deg: float) -> ActionSet:
    """surge (α + 180°), zig (α + 90° + θ), zag (α − 90° − θ); θ = 0 is the standard set."""
    if cast_angle_deg == 0:
        return WIND_RELATIVE
    theta = math.radians(cast_angle_deg)
    return ActionSet(name=f"zigzag_{cast_angle_deg:g}deg", labels=("surge", "zig", "zag"),
                     wind_offsets_rad=(math.pi, math.pi / 2 + theta, -math.pi / 2 - theta))


class ZigzagPolicy(Policy):
    """Surge in the plume; zigzag with growing legs when it is lost."""

    Config = ZigzagConfig

    def __init__(self, config: ZigzagConfig, context: BuildContext) -> None:
        super().__init__(config, context)
        # the meaning of this instance's actions; every Decision carries it to the loop
        self.actions = zigzag_actions(config.cast_angle_deg)

    def reset(self, batch_size: int) -> None:
        # side starts at −first_side: the first loss flips it to first_side
        self._side = np.full(batch_size, -self.config.first_side, dtype=np.int8)
        self._left = np.zeros(batch_size, dtype=np.int64)    # steps left in the current leg
        self._leg = np.zeros(batch_size, dtype=np.float64)   # length of the current full leg
        # "was in the plume" starts True, so a robot that starts outside begins a zigzag
        self._was_in = np.ones(batch_size, dtype=bool)

    def decide(self, obs: Observation, encoded: Encoded, retrieved: Retrieved) -> Decision:
        c = self.config
        ids = obs.agent_ids
        in_plume = np.asarray(obs.concentration_norm) >= c.threshold
        side, left, leg = self._side[ids], self._left[ids], self._leg[ids]

        start = ~in_plume & self._was_in[ids]          # plume just lost: a new zigzag
        side = np.where(start, -side, side)
        leg = np.where(start, float(c.leg_steps), leg)
        left = np.where(start, math.ceil(c.leg_steps / 2), left)

        turn = ~in_plume & ~start & (left <= 0)        # end of a leg: other side, longer leg
        side = np.where(turn, -side, side)
        leg = np.where(turn, leg * c.leg_growth, leg)
        left = np.where(turn, np.rint(leg).astype(np.int64), left)

        actions = np.where(in_plume, SURGE, np.where(side > 0, ZIG, ZAG)).astype(np.int64)
        self._side[ids] = side
        self._left[ids] = np.where(in_plume, left, left - 1)
        self._leg[ids] = leg
        self._was_in[ids] = in_plume
        return Decision(actions, self.actions, info={"in_plume": in_plume})
