"""The component kinds, as abstract base classes (the kinds table: :mod:`oslkit.kinds`).

A component is built once per run from its typed config and a :class:`BuildContext`, then the
loop (:mod:`oslkit.loop`) calls its methods with batches. Every component class declares

* ``Config``: a dataclass whose fields (all with defaults) are the component's settings. It is
  also the Hydra structured-config schema of the component's group option, so a misspelt key or a
  wrong type is rejected when the config is composed. Check values in ``__post_init__`` and raise
  :class:`ValueError` with a sentence saying what is allowed; oslkit adds the config path.
* an implementation of the kind's abstract methods.

Components are registered under a name from a plugin's registration hook (see
:mod:`oslkit.hookspecs`) and selected in config by that name, e.g. ``policy=moth``.
"""

from __future__ import annotations

import asyncio
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, ClassVar, Mapping, Sequence

import numpy as np

from .extras import Dependency
from .types import (
    WIND_RELATIVE, ActionSet, ChatRequest, Command, Completion, Decision, Encoded, Experience,
    Observation, Retrieved, RobotState, SearchArea,
)

__all__ = [
    "Actuator", "BuildContext", "Component", "Encoder", "KINDS", "LLMBackend", "NoConfig",
    "Platform", "Policy", "PlumeMapConfig", "PlumeSource", "PlumeSourceWorld", "Retriever", "Sensor",
    "World",
]


@dataclass
class NoConfig:
    """Config of a component that has no settings."""


@dataclass
class PlumeMapConfig:
    """The map settings every simulated plume source shares: extend it with the model's own.

    The default map is the paper's wind tunnel: x 0…200, y −110…110 units of 1 cm, source at
    (2, 12). Subclasses that define ``__post_init__`` call ``super().__post_init__()``.
    """

    #: mirror the source and the whole field across the x-axis (the paper's flipped map)
    flip: bool = False
    #: the plume's own seed: the same value gives the same plume whatever the run seed
    seed: int = 0
    #: search area (map units)
    x_min: float = 0.0
    x_max: float = 200.0
    y_min: float = -110.0
    y_max: float = 110.0
    source_x: float = 2.0
    source_y: float = 12.0
    #: metres per map unit
    unit_m: float = 0.01
    #: the setup in words, for texts that describe it (the LLM's system prompt: "… find the
    #: source of an odor plume in <environment>"); empty: the plume source's own description
    environment: str = ""

    def __post_init__(self) -> None:
        if not (self.x_min < self.x_max and self.y_min < self.y_max):
            raise ValueError(f"the area must have x_min < x_max and y_min < y_max; got "
                             f"x {self.x_min}…{self.x_max}, y {self.y_min}…{self.y_max}")
        if not (self.x_min <= self.source_x <= self.x_max
                and self.y_min <= self.source_y <= self.y_max):
            raise ValueError(f"source ({self.source_x}, {self.source_y}) lies outside the area "
                             f"x {self.x_min}…{self.x_max}, y {self.y_min}…{self.y_max}; "
                             f"it must lie inside (edges included)")

    def search_area(self) -> SearchArea:
        """The area and source, mirrored when ``flip`` is on."""
        a = SearchArea(self.x_min, self.x_max, self.y_min, self.y_max, self.source_x,
                       self.source_y, self.unit_m)
        return a.mirrored() if self.flip else a


@dataclass
class BuildContext:
    """What a component gets besides its config when it is built.

    Attributes:
        slot: where the component sits in the run config (``"policy"``, ``"sensors.chemical"``).
        rng: the component's own random generator, derived from the run seed and ``slot``.
        dt_s: the control time step in seconds (one loop step).
        cache_dir: a folder for reusable artefacts (generated plume frames, …).
        run_dir: the run's output folder, or None outside a run.
        components: the components built before this one, by slot (``"plume_source"`` first).
        resolve: builds a slot that is not built yet (a session passes its own builder), so a
            component can ask for what it needs whatever the order it is built in.
    """

    slot: str
    rng: np.random.Generator
    dt_s: float = 1.0
    cache_dir: Path = Path(".cache/oslkit")
    run_dir: Path | None = None
    components: Mapping[str, "Component"] = field(default_factory=dict)
    resolve: Callable[[str], "Component"] | None = None

    def component(self, slot: str) -> "Component":
        """The component at ``slot`` (``"world"``, ``"platform"``, ``"llm_backend"`` …)."""
        if slot in self.components:
            return self.components[slot]
        if self.resolve is not None:
            return self.resolve(slot)
        if slot == "world" and "plume_source" in self.components:
            # built on its own (a plugin's unit test): the default world, the plume source's
            return PlumeSourceWorld(NoConfig(), self)
        raise LookupError(f"component {self.slot!r} needs {slot!r}, which is not built yet "
                          f"(built: {sorted(self.components)})")

    @property
    def world(self) -> "World":
        """The run's world: search area, true source and units."""
        return self.component("world")  # type: ignore[return-value]

    @property
    def platform(self) -> "Platform":
        """The run's platform: its connection and clock."""
        return self.component("platform")  # type: ignore[return-value]

    @property
    def motion(self) -> Any:
        """The run's :class:`oslkit.motion.MotionModel`: where an action would take a robot
        in one decision period (for model-based policies)."""
        return self.component("motion")


class Component(ABC):
    """Base of every pluggable component."""

    #: The settings dataclass; also the Hydra schema of this component's config group option.
    Config: ClassVar[type] = NoConfig
    #: The registered name (set on each built instance by the session).
    name: ClassVar[str] = ""
    #: Config slots this component cannot work without (they must not be ``none``), e.g. an
    #: LLM policy's ``("encoder", "llm_backend")``; checked at startup, and built first.
    requires: ClassVar[tuple[str, ...]] = ()
    #: Optional libraries this component needs (:class:`oslkit.extras.Dependency`), e.g. a DQN
    #: policy's ``(Dependency("torch", extra="dqn"),)``; looked up (not imported) at startup, so
    #: that one error names everything a run lacks before anything is built.
    dependencies: ClassVar[tuple[Dependency, ...]] = ()
    #: How often a policy that needs this component should decide, in loop steps, when
    #: ``episode.decision_period_steps`` is left at null (the bundled CPU model: 5, because each
    #: of its answers takes seconds). None: no suggestion (every step).
    suggested_decision_period_steps: ClassVar[int | None] = None

    def __init__(self, config: Any, context: BuildContext) -> None:
        self.config = config
        self.context = context

    def close(self) -> None:
        """Release resources (servers, files, connections). Called once at the end of a run."""


class PlumeSource(Component):
    """The odor plume and the wind: concentration and wind velocity at any position and step."""

    #: what the search takes place in, as a noun phrase ("a wind tunnel"): how texts meant for
    #: people or an LLM describe the setup. Override it in a subclass; a config field
    #: ``environment`` (see :class:`PlumeMapConfig`) overrides it per run.
    environment_description: ClassVar[str] = "an air flow"

    @property
    def environment(self) -> str:
        """The setup in words: the config's ``environment`` when set, else the class's
        :attr:`environment_description`."""
        configured = getattr(getattr(self, "config", None), "environment", "")
        return str(configured) if configured else self.environment_description

    @property
    @abstractmethod
    def area(self) -> SearchArea:
        """The search area and the true source position. Must not need expensive setup."""

    @property
    def cell_size(self) -> float:
        """Grid spacing in map units; the neighbourhood of :meth:`neighborhood` is on it."""
        return 1.0

    @property
    @abstractmethod
    def concentration_scale(self) -> float:
        """The concentration that normalises to c_norm = 1 (paper Eq. 3)."""

    def concentration_range(self) -> tuple[float, float] | None:
        """The smallest and largest concentration anywhere at any step, where the source knows
        them (tabulated frames); None: not known (the default)."""
        return None

    @abstractmethod
    def concentration(self, xy: np.ndarray, step: int) -> np.ndarray:
        """Concentration (B,) at positions xy (B, 2) at lockstep step ``step`` (frames cycle)."""

    def neighborhood(self, xy: np.ndarray, step: int) -> np.ndarray:
        """Concentration (B, 3, 3) in the cell at xy and its 8 neighbours; ``[:, 1, 1]`` is the
        robot's own cell, axis 1 runs along y and axis 2 along x."""
        offsets = np.array([-1.0, 0.0, 1.0]) * self.cell_size
        dy, dx = np.meshgrid(offsets, offsets, indexing="ij")
        pts = xy[:, None, None, :] + np.stack([dx, dy], axis=-1)[None]
        return self.concentration(pts.reshape(-1, 2), step).reshape(len(xy), 3, 3)

    @abstractmethod
    def wind(self, xy: np.ndarray, step: int) -> np.ndarray:
        """Wind velocity (B, 2) = (u, v) in m/s at xy (B, 2); defined outside the plume too."""

    def neighborhood_with_mean(self, xy: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`neighborhood` (B, 3, 3), its mean over the 9 cells (B,)). Sources that can
        tabulate the mean per cell (grid sources) override this for speed."""
        nb = self.neighborhood(xy, step)
        return nb, nb.mean(axis=(1, 2))

    def wind_with_speed(self, xy: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`wind` (B, 2), the wind speed (B,) = hypot(u, v)); overridable like
        :meth:`neighborhood_with_mean`."""
        uv = self.wind(xy, step)
        return uv, np.hypot(uv[:, 0], uv[:, 1])

    def concentration_map(self, step: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x (nx,), y (ny,), c (ny, nx)) for plots: the time-averaged field when ``step`` < 0."""
        a = self.area
        x = np.linspace(a.x_min, a.x_max, 201)
        y = np.linspace(a.y_min, a.y_max, 201)
        gx, gy = np.meshgrid(x, y)
        c = self.concentration(np.stack([gx.ravel(), gy.ravel()], axis=1), max(step, 0))
        return x, y, c.reshape(gy.shape)


class World(Component):
    """What judges an episode and draws a map: the search area, the true source, the units and
    the setup in words. A simulated run takes its world from the plume source (``world=plume``);
    a real arena has a world (``world=map``) and no simulated field."""

    @property
    @abstractmethod
    def area(self) -> SearchArea:
        """The search area and the true source position (map units, ``unit_m`` m each)."""

    @property
    def environment(self) -> str:
        """The setup in words, for texts meant for people and LLM prompts ("a wind tunnel")."""
        return "an air flow"

    def background(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(x (nx,), y (ny,), c (ny, nx)) to draw trajectories over, or None for a plain map."""
        return None


class PlumeSourceWorld(World):
    """The world of the run's plume source (``world=plume``, the default): its area, true
    source, units, description, and its time-averaged concentration map as the background."""

    requires = ("plume_source",)

    def __init__(self, config: Any, context: BuildContext) -> None:
        super().__init__(config, context)
        self.plume: PlumeSource = context.component("plume_source")  # type: ignore[assignment]

    @property
    def area(self) -> SearchArea:
        return self.plume.area

    @property
    def environment(self) -> str:
        return self.plume.environment

    def background(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        return self.plume.concentration_map(step=-1)


class Platform(Component):
    """Owns the connection and the clock of a run: ``sim`` counts steps; a robot platform (ROS)
    holds the node and reads the robot's clock. Sensors and actuators reach it through their
    build context (``context.component("platform")``) and never open their own connection.

    The session connects it before the first episode and disconnects it after the last, on
    every path (it is a context manager); :meth:`close` disconnects too.
    """

    #: whether :meth:`wait_for_step` can block (a real clock); the loop skips the call if not
    paced: ClassVar[bool] = False

    def connect(self) -> None:
        """Open the connection (a ROS node, serial ports). Called once before the run."""

    def disconnect(self) -> None:
        """Close what :meth:`connect` opened. Called once after the run, also on errors."""

    @abstractmethod
    def time_s(self, step: int) -> float:
        """The time of lockstep step ``step`` since the episode started, in seconds."""

    def now_s(self) -> float:
        """The run's clock now, in seconds (for the age of a sensor reading): the robot's clock
        on a robot platform (the ROS clock, ``/clock`` under ``use_sim_time``); a monotonic
        wall clock by default."""
        import time

        return time.monotonic()

    def wait_for_step(self, step: int) -> bool | None:
        """Block until step ``step`` may start (real time); the simulation never waits.

        Returns True when the step started later than its time (an overrun: the loop records
        it per step and counts it per trial), False when on time, None when not tracked."""
        return None

    def close(self) -> None:
        self.disconnect()

    def __enter__(self) -> "Platform":
        self.connect()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.disconnect()


class Sensor(Component):
    """Reads named channels for a batch of robots.

    The loop merges every configured sensor's channels into one :class:`Observation`. Required
    overall: ``concentration`` and ``concentration_norm`` (a chemical sensor) and ``wind_u``,
    ``wind_v`` (an anemometer); any other channel is passed on in ``Observation.channels``.
    """

    #: The channel names :meth:`read` returns.
    channels: ClassVar[tuple[str, ...]] = ()

    def reset(self, batch_size: int) -> None:
        """Start a new batch of episodes (clear filter states)."""

    @abstractmethod
    def read(self, state: RobotState, step: int, agent_ids: np.ndarray) -> dict[str, np.ndarray]:
        """Channels (each (B,) or (B, …)) for the robots ``agent_ids`` whose poses are ``state``."""

    def reading_range(self, channel: str) -> tuple[float, float] | None:
        """The smallest and largest value ``channel`` can take, where the sensor knows them (a
        clipped ADC, a noiseless reading of a tabulated plume), so that a threshold no reading
        can cross is refused at startup; None: not known or not bounded (the default)."""
        return None


class Encoder(Component):
    """Turns an observation into what a retriever and a policy read: text and/or features."""

    @abstractmethod
    def encode(self, obs: Observation) -> Encoded:
        """Encode a batch; ``texts`` has one scenario description per robot when produced."""


class Retriever(Component):
    """A memory of past experiences, queried for the top-k most similar to each scenario."""

    @abstractmethod
    def retrieve(self, encoded: Encoded, k: int | None = None) -> Retrieved:
        """Top-k experiences and their similarity scores per robot (best first). ``k`` None
        means the configured k; 0 gives empty lists."""

    def add(self, experiences: Sequence[Experience]) -> None:
        """Store experiences (memory builders call this)."""
        raise NotImplementedError(f"retriever {self.name!r} is read-only")


class LLMBackend(Component):
    """A chat-completion service. Implement :meth:`acomplete`; a batch is answered concurrently."""

    @abstractmethod
    async def acomplete(self, requests: Sequence[ChatRequest]) -> list[Completion]:
        """One Completion per request, in order. Failures come back as ``Completion(error=…)``
        after the backend's own retries, never as exceptions, so one bad call cannot stop a batch."""

    def complete(self, requests: Sequence[ChatRequest]) -> list[Completion]:
        """Blocking wrapper of :meth:`acomplete`."""
        return asyncio.run(self.acomplete(requests))


class Policy(Component):
    """Chooses an action per robot from the observation, its encoding and retrieved experiences."""

    #: What the integer actions mean (the loop turns them into headings).
    action_set: ClassVar[ActionSet] = WIND_RELATIVE

    def reset(self, batch_size: int) -> None:
        """Start a new batch of ``batch_size`` episodes; per-robot state is indexed by agent id."""

    def observe(self, obs: Observation) -> None:
        """See one step's observation, every step (also between decisions, when
        ``episode.decision_period_steps`` > 1), before :meth:`decide` on decision steps: a
        model-based policy updates its belief here. The default ignores it, at no cost (the
        loop does not call a policy that does not override it)."""

    @abstractmethod
    def decide(self, obs: Observation, encoded: Encoded, retrieved: Retrieved) -> Decision:
        """Actions (B,) for the robots in ``obs`` (``obs.agent_ids`` index per-robot state)."""


class Actuator(Component):
    """Moves the robots: integrates commands in simulation, or drives a real robot."""

    @abstractmethod
    def reset(self, position: np.ndarray, heading_rad: np.ndarray) -> RobotState:
        """Place (or check) the robots at the start poses; returns the state of the whole batch."""

    @abstractmethod
    def apply(self, command: Command, agent_ids: np.ndarray) -> RobotState:
        """Execute one step's commands for the robots ``agent_ids`` (the others stay still);
        returns the new state of the whole batch, in new arrays (never modify arrays returned
        earlier: observations and observers still hold them)."""

    @property
    @abstractmethod
    def state(self) -> RobotState:
        """The current state of the whole batch."""

    def stop(self) -> None:
        """Bring every robot to rest now (a zero velocity command). Called on every way out of
        a run — its end, Ctrl-C, an error anywhere — before the platform disconnects; the
        simulation has nothing to stop."""

    def predict(self, state: RobotState, command: Command, steps: int = 1) -> RobotState:
        """Where robots at ``state`` (n robots) would be after ``steps`` steps of ``command``,
        without moving anything (a policy's motion model asks this). The default is the
        kinematic model, a straight line at the commanded heading (Eq. 5); actuators whose
        robots turn or accelerate override it."""
        unit_m = self.context.world.area.unit_m
        step = np.asarray(command.speed_mps, dtype=np.float64) * (self.context.dt_s / unit_m)
        phi = np.asarray(command.heading_rad, dtype=np.float64)
        move = steps * np.stack([step * np.cos(phi), step * np.sin(phi)], axis=-1)
        return RobotState(np.asarray(state.position) + move,
                          np.broadcast_to(phi, np.shape(state.heading_rad)).copy())


#: kind name → interface (derived from the kinds table, :data:`oslkit.kinds.KINDS`)
KINDS: dict[str, type[Component]] = {
    "plume_source": PlumeSource,
    "world": World,
    "platform": Platform,
    "sensor": Sensor,
    "encoder": Encoder,
    "retriever": Retriever,
    "llm_backend": LLMBackend,
    "policy": Policy,
    "actuator": Actuator,
}
