"""Frozen value types passed between the pipeline stages.

Every array has a leading batch axis ``B`` (the robots advancing in lockstep); batch size 1 is
the hardware case. Positions are in the plume source's *map units* (``SearchArea.unit_m`` metres
each: 1 cm for the paper's wind tunnel), velocities in m/s, angles in radians unless a name says
``_deg``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = [
    "ActionSet",
    "COMPASS",
    "Command",
    "Completion",
    "ChatRequest",
    "Decision",
    "Encoded",
    "Experience",
    "Observation",
    "Outcome",
    "Retrieved",
    "RobotState",
    "SearchArea",
    "VectorFrames",
    "WIND_RELATIVE",
]


@dataclass(frozen=True)
class SearchArea:
    """The rectangle a robot may search, and where the source is, in map units."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    source_x: float
    source_y: float
    unit_m: float = 0.01  # metres per map unit (the paper: 1 unit = 1 cm)

    @property
    def source(self) -> np.ndarray:
        return np.array([self.source_x, self.source_y], dtype=np.float64)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Boolean mask (B,) of the positions (B, 2) that lie inside the area, edges included."""
        x, y = xy[..., 0], xy[..., 1]
        return (x >= self.x_min) & (x <= self.x_max) & (y >= self.y_min) & (y <= self.y_max)

    def mirrored(self) -> "SearchArea":
        """The area mirrored across the x-axis (the paper's flipped map)."""
        return SearchArea(self.x_min, self.x_max, -self.y_max, -self.y_min,
                          self.source_x, -self.source_y, self.unit_m)

    def describe(self) -> str:
        return (f"x {self.x_min:g}…{self.x_max:g}, y {self.y_min:g}…{self.y_max:g} "
                f"(1 unit = {self.unit_m:g} m), source at ({self.source_x:g}, {self.source_y:g})")


@dataclass(frozen=True)
class VectorFrames:
    """A time series of 2-D vector fields on a regular grid: what a PIV system produces.

    The simulated wind tunnel and every measured-PIV loader produce this one representation.

    Attributes:
        x: (nx,) ascending cell-centre x coordinates, map units.
        y: (ny,) ascending cell-centre y coordinates, map units.
        u, v: (T, ny, nx) float32 velocity components, in ``velocity_unit``.
        valid: (T, ny, nx) bool; False where no vector was measured (no seeding, a PIV
            outlier, a masked region). ``u`` and ``v`` are 0 there.
        frame_dt_s: time between consecutive frames, seconds.
        velocity_unit: unit of ``u`` and ``v`` (``"m/s"`` once calibrated).
        metadata: free-form provenance (source file, generator parameters, …).
    """

    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    valid: np.ndarray
    frame_dt_s: float = 1.0
    velocity_unit: str = "m/s"
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        shape = self.u.shape
        if self.u.ndim != 3 or self.u.shape[1:] != (len(self.y), len(self.x)):
            raise ValueError(f"u must have shape (T, {len(self.y)}, {len(self.x)}), got {self.u.shape}")
        if self.v.shape != shape or self.valid.shape != shape:
            raise ValueError(f"u, v and valid must share one shape; got {self.u.shape}, "
                             f"{self.v.shape}, {self.valid.shape}")

    @property
    def n_frames(self) -> int:
        return int(self.u.shape[0])

    @property
    def spacing(self) -> tuple[float, float]:
        """(dx, dy) grid spacing in map units."""
        dx = float(self.x[1] - self.x[0]) if len(self.x) > 1 else 1.0
        dy = float(self.y[1] - self.y[0]) if len(self.y) > 1 else 1.0
        return dx, dy

    def speed(self) -> np.ndarray:
        """|V| = sqrt(u² + v²) per vector, (T, ny, nx): the paper's concentration (Eq. 2)."""
        return np.hypot(self.u, self.v)

    def mirrored(self) -> "VectorFrames":
        """Mirror across the x-axis: y → −y, v → −v (the paper's flipped map)."""
        return VectorFrames(
            x=self.x, y=-self.y[::-1].copy(),
            u=self.u[:, ::-1, :].copy(), v=-self.v[:, ::-1, :].copy(),
            valid=self.valid[:, ::-1, :].copy(), frame_dt_s=self.frame_dt_s,
            velocity_unit=self.velocity_unit, metadata={**self.metadata, "mirrored": True})


@dataclass(frozen=True)
class RobotState:
    """Where the robots are: position (B, 2) in map units, heading (B,) in radians from +x."""

    position: np.ndarray
    heading_rad: np.ndarray


@dataclass(frozen=True)
class Observation:
    """What the robots sensed at one step, assembled from every configured sensor's channels.

    Attributes:
        step: lockstep step index k (the robot reads plume frame k, cycling).
        time_s: ``step * dt_s``.
        agent_ids: (B,) indices of these robots in the whole batch, so stateful components
            can keep per-robot memory while finished episodes drop out of the batch.
        position: (B, 2) map units. heading_rad: (B,).
        concentration: (B,) raw concentration at the robot (for the PIV plume, |V| — Eq. 2).
        concentration_norm: (B,) c_norm in [0, 1] for adaptive speed (Eq. 3).
        wind_u, wind_v: (B,) wind velocity in m/s; NaN where the anemometer reports none.
        channels: every channel the sensors produced, by name (includes the above).
    """

    step: int
    time_s: float
    agent_ids: np.ndarray
    position: np.ndarray
    heading_rad: np.ndarray
    concentration: np.ndarray
    concentration_norm: np.ndarray
    wind_u: np.ndarray
    wind_v: np.ndarray
    channels: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def batch_size(self) -> int:
        return int(self.position.shape[0])

    @property
    def wind_speed_mps(self) -> np.ndarray:
        return np.hypot(self.wind_u, self.wind_v)

    @property
    def wind_direction_rad(self) -> np.ndarray:
        """α: the direction the wind blows *toward*, radians from +x (paper Eq. 4)."""
        return np.arctan2(self.wind_v, self.wind_u)

    def select(self, rows: np.ndarray) -> "Observation":
        """The observation of the robots at positions ``rows`` of this batch (every channel
        taken along the batch axis; ``agent_ids`` follow)."""
        rows = np.asarray(rows, dtype=np.int64)
        return Observation(step=self.step, time_s=self.time_s, agent_ids=self.agent_ids[rows],
                           position=self.position[rows], heading_rad=self.heading_rad[rows],
                           concentration=self.concentration[rows],
                           concentration_norm=self.concentration_norm[rows],
                           wind_u=self.wind_u[rows], wind_v=self.wind_v[rows],
                           channels={k: np.asarray(v)[rows] for k, v in self.channels.items()})


@dataclass(frozen=True)
class Encoded:
    """An encoder's output for a batch: texts (scenario descriptions) and/or numeric features."""

    texts: Sequence[str] | None = None
    features: np.ndarray | None = None


@dataclass(frozen=True)
class Experience:
    """A remembered question/answer pair: the scenario text, the reasoning and the action taken."""

    scenario: str
    reasoning: str
    action: int
    metadata: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Retrieved:
    """Top-k experiences per robot: ``experiences[b]`` is a list of up to k, best first, and
    ``scores[b][i]`` the cosine similarity of ``experiences[b][i]`` to robot b's scenario."""

    experiences: Sequence[Sequence[Experience]] = ()
    scores: Sequence[Sequence[float]] = ()

    @staticmethod
    def empty(batch_size: int) -> "Retrieved":
        return Retrieved(experiences=[[] for _ in range(batch_size)],
                         scores=[[] for _ in range(batch_size)])


@dataclass(frozen=True)
class ChatRequest:
    """One chat completion to make: OpenAI-style messages plus sampling parameters."""

    messages: Sequence[Mapping[str, str]]
    params: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Completion:
    """An LLM backend's answer to one ChatRequest. ``error`` is set (and ``text`` empty) when the
    call failed after its retries; the caller decides on a fallback."""

    text: str
    latency_s: float = 0.0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    cached: bool = False
    error: str | None = None


class ActionSetName(str, Enum):
    WIND_RELATIVE = "wind_relative"
    COMPASS = "compass"


@dataclass(frozen=True)
class ActionSet:
    """The meaning of a policy's integer actions: the heading each one commands.

    ``wind_offsets_rad[a]`` is added to the wind direction α (wind-relative sets), or
    ``absolute_rad[a]`` is used as is (compass sets); exactly one of the two is given. A NaN
    angle keeps the robot's heading. ``speed_factors[a]`` (optional) scales the speed rule's
    speed for action a: 0 for "stay", 0.5 for "half speed"; None: every action at full speed.
    """

    name: str
    labels: tuple[str, ...]
    wind_offsets_rad: tuple[float, ...] | None = None
    absolute_rad: tuple[float, ...] | None = None
    speed_factors: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        given = [t for t in (self.wind_offsets_rad, self.absolute_rad) if t is not None]
        if len(given) != 1 or len(given[0]) != len(self.labels):
            raise ValueError(f"action set {self.name!r}: give wind_offsets_rad or absolute_rad, "
                             f"one angle per label")
        if self.speed_factors is not None and (
                len(self.speed_factors) != len(self.labels)
                or not all(0.0 <= f <= 1.0 for f in self.speed_factors)):
            raise ValueError(f"action set {self.name!r}: speed_factors needs one factor in [0, 1] "
                             f"per label")
        # the angle table as an array once, not per step
        object.__setattr__(self, "_table", np.asarray(given[0], dtype=np.float64))
        object.__setattr__(self, "_factors", None if self.speed_factors is None
                           else np.asarray(self.speed_factors, dtype=np.float64))

    @property
    def n(self) -> int:
        return len(self.labels)

    def headings(self, actions: np.ndarray, wind_direction_rad: np.ndarray) -> np.ndarray:
        """Heading φ (B,) in radians for integer actions (B,)."""
        angles = self._table.take(actions)
        if self.wind_offsets_rad is not None:
            return wind_direction_rad + angles
        return angles + 0.0 * wind_direction_rad

    def scale_speed(self, actions: np.ndarray, speed_mps: np.ndarray) -> np.ndarray:
        """The speed (B,) of each action: ``speed_mps`` times its factor (if the set has any)."""
        if self._factors is None:
            return speed_mps
        return speed_mps * self._factors.take(actions)


#: The paper's actions (Eq. 4): 0 = surge, φ = α + 180° (against the wind); 1 = cast,
#: φ = α + 90° (across the wind). Action 2, cast to the other side (φ = α − 90°), is ours: it lets
#: a policy alternate its cast side and mirrors action 1 on the flipped map.
WIND_RELATIVE = ActionSet(
    name=ActionSetName.WIND_RELATIVE.value,
    labels=("surge", "cast", "cast_other_side"),
    wind_offsets_rad=(np.pi, np.pi / 2, -np.pi / 2),
)

#: The DQN's actions: move left, down, right, up (−x, −y, +x, +y).
COMPASS = ActionSet(
    name=ActionSetName.COMPASS.value,
    labels=("left", "down", "right", "up"),
    absolute_rad=(np.pi, -np.pi / 2, 0.0, np.pi / 2),
)


#: Eight compass headings (east first, counter-clockwise) and "stay" (speed 0, heading kept):
#: for grid-world and Bayesian policies that must be able to stand still.
COMPASS8_STAY = ActionSet(
    name="compass8_stay",
    labels=("east", "northeast", "north", "northwest", "west", "southwest", "south",
            "southeast", "stay"),
    absolute_rad=tuple(k * np.pi / 4 for k in range(8)) + (float("nan"),),
    speed_factors=(1.0,) * 8 + (0.0,),
)


@dataclass(frozen=True)
class Decision:
    """A policy's choice for a batch: integer ``actions`` (B,) in ``action_set`` and optional
    per-robot ``info`` arrays or lists of length B (reasoning text, fallback flags, latency…)
    that are written to the per-decision records."""

    actions: np.ndarray
    action_set: ActionSet = WIND_RELATIVE
    info: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Command:
    """What the actuator executes for one step: heading φ (B,) radians and speed (B,) in m/s."""

    heading_rad: np.ndarray
    speed_mps: np.ndarray


class Outcome(str, Enum):
    """Why an episode ended."""

    SUCCESS = "success"
    TIMEOUT = "timeout"
    OUT_OF_BOUNDS = "out_of_bounds"
    #: stopped for a reason that is not the policy's doing (a stale sensor or odometry, the
    #: operator's abort key): the trial measured nothing and is left out of the success rate
    ABORTED = "aborted"
    RUNNING = "running"
