"""Fixtures of the Turtlebot3 hardware tests: real pseudo-terminal pairs (socat, see
serial_rig.py) and the serial sensors built on the arena's map."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Iterator

import numpy as np
import pytest

from oslkit.interfaces import BuildContext
from oslkit_plugins.world import MapConfig, MapWorld
from serial_rig import PtyPair
# the ROS 1 fixtures (a real rosmaster on 127.0.0.1; ros1_fixtures.py, docs/ros.md)
from ros1_fixtures import ros1_installed, ros_master, ros_node, ros_transport  # noqa: F401
# the ROS 2 fixtures (every ROS 2 node a subprocess: a process runs one ROS; ros2_fixtures.py)
from ros2_fixtures import ros2_env, ros2_installed, ros2_node, ros2_process  # noqa: F401


@pytest.fixture
def pty_pair(tmp_path: Path) -> Iterator[Callable[[str], PtyPair]]:
    """``pty_pair(name)`` → a :class:`PtyPair` (closed on teardown)."""
    pairs: list[PtyPair] = []

    def _make(name: str) -> PtyPair:
        pairs.append(PtyPair(tmp_path, name))
        return pairs[-1]

    yield _make
    for pair in pairs:
        pair.close()


@pytest.fixture
def build_sensor() -> Iterator[Callable[..., object]]:
    """``build_sensor(cls, clock=None, dt_s=1.0, **settings)`` → a built serial sensor on the
    arena's map (closed on teardown)."""
    built = []

    def _build(cls, clock=None, dt_s: float = 1.0, slot: str = "sensors.test", **settings):
        ctx0 = BuildContext(slot="world", rng=np.random.default_rng(0), dt_s=dt_s)
        world = MapWorld(MapConfig(x_max=820, y_min=-165, y_max=165, source_x=60, source_y=0),
                         ctx0)
        components = {"world": world}
        if clock is not None:
            components["platform"] = clock
        ctx = BuildContext(slot=slot, rng=np.random.default_rng(0), dt_s=dt_s,
                           components=components)
        sensor = cls(cls.Config(**settings), ctx)
        built.append(sensor)
        return sensor

    yield _build
    for sensor in built:
        sensor.close()

