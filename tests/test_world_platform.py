"""The world apart from the simulated field, and the platform that owns a run's clock.

A run is judged on its ``world`` (search area, true source, units). ``world=plume`` (the
default) is the plume source's map; ``world=map`` is a fixed map for a setup with no simulated
field (``plume_source=none``), which is valid as long as no component reads the field. The
``platform`` is connected around the run on every path and gives the loop its clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from oslkit.app import compose
from oslkit.hookspecs import hookimpl
from oslkit.interfaces import Platform, Sensor
from oslkit.plugins import make_plugin_manager
from oslkit.session import Session
from oslkit.types import RobotState

#: a map like the real arena's, with no simulated field
ARENA_MAP = ["world=map", "plume_source=none", "world.x_max=820", "world.y_min=-165",
             "world.y_max=165", "world.source_x=60", "world.source_y=0",
             "episode.start.mode=fixed", "episode.start.positions=[[640,0],[540,90]]",
             "episode.trials=2", "episode.time_limit_s=30"]


@dataclass
class SteadyConfig:
    concentration: float = 0.0


class SteadyWindSensor(Sensor):
    """Reads no field (as a robot's topics would): a steady wind toward +x and a fixed
    concentration, so every robot casts across the wind."""

    Config = SteadyConfig
    channels = ("concentration", "concentration_norm", "wind_u", "wind_v")

    def read(self, state: RobotState, step: int, agent_ids: np.ndarray) -> dict[str, np.ndarray]:
        n = len(agent_ids)
        c = np.full(n, self.config.concentration)
        return {"concentration": c, "concentration_norm": np.zeros(n), "wind_u": np.full(n, 0.6),
                "wind_v": np.zeros(n)}


@dataclass
class ClockConfig:
    step_s: float = 2.0


class RecordingPlatform(Platform):
    """A platform that records its life cycle and paces every step."""

    Config = ClockConfig
    paced = True
    events: list[str] = []

    def connect(self) -> None:
        self.events.append("connect")

    def disconnect(self) -> None:
        if not self.events or self.events[-1] != "disconnect":
            self.events.append("disconnect")

    def time_s(self, step: int) -> float:
        return step * self.config.step_s

    def wait_for_step(self, step: int) -> None:
        self.events.append(f"wait {step}")


class LifeCycle:
    """Observer: when the run starts and ends, relative to the platform's events."""

    @hookimpl
    def on_run_start(self, run):
        RecordingPlatform.events.append("run start")

    @hookimpl
    def on_run_end(self, run, results, interrupted):
        RecordingPlatform.events.append("run end")


def _session(fake_plugin, cache_dir, *overrides, observers=()):
    pm = make_plugin_manager(plugins=[fake_plugin("test_world_parts", {
        "sensor": {"steady_wind": SteadyWindSensor}, "platform": {"recording": RecordingPlatform}}),
        *observers])
    cfg = compose([f"cache_dir={cache_dir}", "output.progress=false", *overrides], pm=pm)
    return Session(cfg, pm=pm)


def test_a_map_world_without_a_field_runs_when_no_component_reads_the_field(fake_plugin, cache_dir,
                                                                            tmp_path):
    from oslkit.plotting import plot_trajectories

    with _session(fake_plugin, cache_dir, *ARENA_MAP, "sensor@sensors.chemical=steady_wind",
                  "~sensors.anemometer", "actuator=unicycle") as session:
        world = session.pipeline.world
        assert (world.area.x_max, world.area.source_x, world.environment) == (820, 60, "an indoor arena")
        results = session.run_trials()
        plot = plot_trajectories(world, results, tmp_path / "t.png")
    assert len(results) == 2 and all(r.steps > 0 for r in results)
    assert plot.stat().st_size > 0  # drawn without a concentration map
    # judged on the map: a robot that leaves it is out of bounds on the map's edges
    for r in results:
        if r.outcome.value == "out_of_bounds":
            assert not world.area.contains(r.final[None])[0]


def test_a_sensor_that_reads_the_field_is_refused_without_one(run_cli):
    status, out, err = run_cli(*ARENA_MAP)
    assert status == 2 and "Traceback" not in out + err
    assert "sensors.chemical=chemical needs plume_source to be set, but plume_source=none" in err


def test_the_default_world_is_the_plume_sources(make_session):
    session = make_session("plume_source.flip=true")
    world, plume = session.pipeline.world, session.pipeline.plume_source
    assert world.area == plume.area and world.area.source_y == -12  # the flipped map
    assert world.environment == "a wind tunnel"
    x, y, c = world.background()
    assert c.shape == (len(y), len(x))


def test_the_platform_is_connected_around_the_run_and_gives_the_clock(fake_plugin, cache_dir):
    RecordingPlatform.events = []
    seen: list[float] = []

    class Times:
        @hookimpl
        def on_step_end(self, step, observation, decision, command, state):
            seen.append(observation.time_s)

    with _session(fake_plugin, cache_dir, "platform=recording", "platform.step_s=0.5",
                  "episode.trials=1", "episode.time_limit_s=4",
                  observers=[LifeCycle(), Times()]) as session:
        results = session.run_trials()
    events = RecordingPlatform.events
    assert events[:2] == ["connect", "run start"] and events[-2:] == ["run end", "disconnect"]
    assert [e for e in events if e.startswith("wait")] == [f"wait {k}" for k in range(results[0].steps)]
    assert seen == [0.5 * k for k in range(results[0].steps)]


def test_the_platform_is_disconnected_when_a_component_fails(fake_plugin, cache_dir):
    RecordingPlatform.events = []

    class Boom:
        @hookimpl
        def on_step_end(self, step, observation, decision, command, state):
            if step == 2:
                raise RuntimeError("a sensor cable came loose")

    with _session(fake_plugin, cache_dir, "platform=recording", "episode.trials=1",
                  observers=[LifeCycle(), Boom()]) as session:
        with pytest.raises(RuntimeError, match="cable"):
            session.run_trials()
    assert RecordingPlatform.events[-2:] == ["run end", "disconnect"]


def test_a_component_asks_for_what_it_needs_in_any_build_order(make_session):
    """Slots are built in the kinds table's order, moved by ``requires``; a component that asks
    its context for another slot gets it built on demand (the actuator asks for the world)."""
    session = make_session()
    order = session.build_order
    assert order.index("plume_source") < order.index("world") < order.index("actuator")
    assert order.index("actuator") < order.index("policy")  # a policy may ask the motion model
    fresh = make_session()
    actuator = fresh.build("actuator")  # nothing else built yet
    assert "world" in fresh._components and actuator.unit_m == 0.01


def test_a_cycle_of_requirements_is_one_clear_error():
    from oslkit.kinds import KINDS, build_order

    rows = {k.name: k for k in KINDS}
    slots = [("world", rows["world"]), ("platform", rows["platform"])]
    with pytest.raises(ValueError, match="cycle: world → platform → world"):
        build_order(slots, {"world": ("platform",), "platform": ("world",)})
    assert build_order(slots, {"world": ("platform",)}) == ["platform", "world"]


def test_the_actuator_stops_the_robots_before_the_platform_disconnects(fake_plugin, cache_dir):
    """On every way out of a run — here a failure mid-run — the session stops the robots while
    the connection is still open (a real robot would keep its last velocity otherwise)."""
    from oslkit_plugins.kinematic import KinematicActuator

    class StoppingActuator(KinematicActuator):
        def stop(self):
            RecordingPlatform.events.append("stop robots")

    class Boom:
        @hookimpl
        def on_step_end(self, step, observation, decision, command, state):
            if step == 1:
                raise RuntimeError("the LLM server went away")

    RecordingPlatform.events = []
    pm = make_plugin_manager(plugins=[fake_plugin("test_stopping", {
        "platform": {"recording": RecordingPlatform}, "actuator": {"stopping": StoppingActuator}}),
        Boom()])
    cfg = compose([f"cache_dir={cache_dir}", "output.progress=false", "platform=recording",
                   "actuator=stopping", "episode.trials=1"], pm=pm)
    with Session(cfg, pm=pm) as session:
        with pytest.raises(RuntimeError, match="went away"):
            session.run_trials()
    events = RecordingPlatform.events
    assert events[-2:] == ["stop robots", "disconnect"]
